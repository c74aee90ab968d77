"""Training (PyTorch): the network, batches, the training loop and the ONNX export. Not needed to
generate: inference runs the exported ONNX files (onnx_model.py)."""
