# giant_record (giant_bringup.record: every topic -> MCAP) and giant_topic (giant_bringup.topic_tool:
# list / echo / hz / info on the PyPI wheels, which have no ros2 CLI).
giant_record:
  ros__parameters:
    queue_depth: 100           # per-topic subscription depth: bursts while the writer flushes a chunk
    discovery_period_s: 0.2    # how often the graph is polled for new topics
    chunk_size_bytes: 1048576  # MCAP chunk size; a chunk is compressed and written when full ...
    flush_period_s: 1.0        # ... or this often: a hard kill (SIGKILL, crash) loses at most this
    compression: zstd          # zstd | lz4 | none
    drain_timeout_s: 1.0       # on stop: keep taking already-delivered messages this long at most
giant_topic:
  ros__parameters:
    queue_depth: 10            # echo / hz subscription depth
    discovery_min_s: 3.5       # list / info: listen to discovery at least this long (Fast DDS
                               # announces every participant every 3 s; a newcomer is not always
                               # answered at once) ...
    discovery_quiet_s: 0.5     # ... and until nothing in the graph changed this long ...
    discovery_timeout_s: 8.0   # ... but at most this long
    truncate_length: 128       # echo: longer arrays and strings are cut (ros2 topic echo's default)
    hz_window: 10000           # hz: intervals kept for the statistics
    hz_print_period_s: 1.0     # hz: seconds between printed lines
    teardown_timeout_s: 10.0   # after the answer: a DDS teardown that stalls longer ends the
                               # process (exit 1, the stall's stack on stderr), never a hang
