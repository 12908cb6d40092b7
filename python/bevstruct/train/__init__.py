"""Training tooling for the YOLO-OBB detector: data, model, loss, metrics, training."""
