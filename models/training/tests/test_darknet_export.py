"""The exported Darknet files must give, through OpenCV's importer, what the PyTorch model gives."""

import struct

import cv2
import numpy as np
import pytest
import torch

from models.training.darknet_export import (cfg_trained_input_size, export, parse_cfg_model_config, read_weights,
                                            set_cfg_input_size)
from models.training.model import AppleYolo, ModelConfig, predict


def _randomised_model(cfg: ModelConfig, seed: int) -> AppleYolo:
    torch.manual_seed(seed)
    model = AppleYolo(cfg)
    # Non-trivial BN statistics and head weights, as after training, so a swapped beta/gamma/mean/var
    # or a wrong eps correction would show.
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.3, 0.3)
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(1e-4, 2.0)
    model.eval()
    return model


def _opencv_rows(cfg_path, weights_path, image: np.ndarray) -> np.ndarray:
    net = cv2.dnn.readNetFromDarknet(str(cfg_path), str(weights_path))
    net.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)
    blob = cv2.dnn.blobFromImage(image, 1.0 / 255.0, swapRB=False, crop=False)
    net.setInput(blob)
    outs = net.forward(net.getUnconnectedOutLayersNames())
    return np.concatenate([o.reshape(-1, o.shape[-1]) for o in outs], 0)


@pytest.mark.parametrize("width,size,three_heads", [(0.25, 320, True), (0.5, 416, False), (0.25, 256, False)])
def test_opencv_matches_pytorch(tmp_path, width, size, three_heads):
    n = 9 if three_heads else 6
    anchors = tuple((6 + 9 * i, 7 + 8 * i) for i in range(n))
    cfg = ModelConfig(width_multiple=width, input_size=size, three_heads=three_heads, anchors=anchors)
    model = _randomised_model(cfg, seed=3)
    cfg_path, weights_path = export(model, tmp_path, images_seen=1234)

    rng = np.random.default_rng(5)
    image = rng.integers(0, 256, (size, size, 3), dtype=np.uint8)
    ours = predict(model, torch.from_numpy(image).permute(2, 0, 1)[None].float() / 255.0)[0].numpy()
    theirs = _opencv_rows(cfg_path, weights_path, image)

    assert theirs.shape == ours.shape
    # Box centres/sizes are normalised to the input, scores in [0, 1]: 1e-4 is far below one pixel.
    np.testing.assert_allclose(theirs, ours, atol=1e-4, rtol=0)
    # Objectness must vary, otherwise the comparison above would say little.
    assert ours[:, 4].std() > 1e-3


def test_weights_round_trip(tmp_path):
    cfg = ModelConfig(width_multiple=0.25, input_size=320)
    model = _randomised_model(cfg, seed=1)
    _, weights_path = export(model, tmp_path, images_seen=77)
    header = weights_path.read_bytes()[:20]
    assert struct.unpack("<iiiQ", header) == (0, 2, 5, 77)

    loaded = AppleYolo(parse_cfg_model_config(tmp_path / "apple.cfg"))
    assert loaded.cfg == cfg
    assert read_weights(loaded, weights_path) == 77
    loaded.eval()
    x = torch.rand(1, 3, 320, 320)
    for a, b in zip(model(x), loaded(x)):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_truncated_weights_are_rejected(tmp_path):
    cfg = ModelConfig(width_multiple=0.25, input_size=320)
    model = _randomised_model(cfg, seed=1)
    _, weights_path = export(model, tmp_path)
    data = weights_path.read_bytes()
    weights_path.write_bytes(data[:-8])
    with pytest.raises(ValueError, match=r"apple.weights: \d+ bytes, the architecture needs \d+"):
        read_weights(AppleYolo(cfg), weights_path)


def test_a_cfg_rewritten_to_a_larger_input_runs_the_same_weights_at_that_size(tmp_path):
    cfg = ModelConfig(width_multiple=0.25, input_size=320,
                      anchors=tuple((6 + 9 * i, 7 + 8 * i) for i in range(9)))
    model = _randomised_model(cfg, seed=4)
    cfg_path, weights_path = export(model, tmp_path)
    original = cfg_path.read_text()

    assert set_cfg_input_size(cfg_path, 416) == 320
    text = cfg_path.read_text()
    net = text.split("[convolutional]")[0]
    assert "width=416\n" in net and "height=416\n" in net and "320" not in net.split("[net]")[1]
    assert "# width_multiple=0.25 heads=3 input=416 trained_input=320\n" in text
    assert "trained at 320x320, deployed at 416x416" in text
    deployed = parse_cfg_model_config(cfg_path)
    assert deployed.input_size == 416 and deployed.anchors == cfg.anchors
    assert cfg_trained_input_size(cfg_path) == 320

    # Idempotent, and going back to the trained size gives the exported file byte for byte.
    set_cfg_input_size(cfg_path, 416)
    assert cfg_path.read_text() == text
    assert set_cfg_input_size(cfg_path, 448) == 320
    assert "input=448 trained_input=320" in cfg_path.read_text()
    set_cfg_input_size(cfg_path, 320)
    assert cfg_path.read_text() == original
    set_cfg_input_size(cfg_path, 416)

    # OpenCV at 416 gives what the PyTorch model with the same weights gives at 416: boxes normalised by
    # the actual input, anchors unchanged in pixels, a 13/26/52 grid.
    at416 = AppleYolo(deployed)
    read_weights(at416, weights_path)
    at416.eval()
    image = np.random.default_rng(6).integers(0, 256, (416, 416, 3), dtype=np.uint8)
    ours = predict(at416, torch.from_numpy(image).permute(2, 0, 1)[None].float() / 255.0)[0].numpy()
    theirs = _opencv_rows(cfg_path, weights_path, image)
    assert theirs.shape[0] == 3 * (13 * 13 + 26 * 26 + 52 * 52)
    np.testing.assert_allclose(theirs, ours, atol=1e-4, rtol=0)


def test_an_input_size_the_strides_cannot_divide_or_a_foreign_cfg_is_rejected(tmp_path):
    cfg_path, _ = export(_randomised_model(ModelConfig(), seed=1), tmp_path)
    before = cfg_path.read_text()
    with pytest.raises(ValueError, match="input_size=400: must be a multiple of 32"):
        set_cfg_input_size(cfg_path, 400)
    assert cfg_path.read_text() == before
    foreign = tmp_path / "yolov4-tiny.cfg"
    foreign.write_text("[net]\nwidth=416\nheight=416\n")
    with pytest.raises(ValueError, match=r"yolov4-tiny.cfg: not a cfg written by models/training"):
        set_cfg_input_size(foreign, 320)
