"""GIANT learned local navigation policy (ONNX), training, baselines and evaluation."""
