"""The frozen frame encoders: the shipped ImageNet weights in our EfficientNet-Lite0, R3M's layout."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vgsd_ros.learning.encoders import load_encoder, resnet_depth


def torchvision_resnet_shapes(depth: int) -> dict[str, tuple[int, ...]]:
    """Parameter and buffer names and shapes of torchvision's ResNet-18/50 without ``fc``,
    written out from torchvision's layout (not from our definition), so the loader is checked
    against the layout R3M's files have."""
    blocks, bottleneck = {18: ((2, 2, 2, 2), False), 50: ((3, 4, 6, 3), True)}[depth]
    shapes: dict[str, tuple[int, ...]] = {}

    def bn(name: str, c: int) -> None:
        shapes.update(
            {
                f"{name}.weight": (c,),
                f"{name}.bias": (c,),
                f"{name}.running_mean": (c,),
                f"{name}.running_var": (c,),
                f"{name}.num_batches_tracked": (),
            }
        )

    shapes["conv1.weight"] = (64, 3, 7, 7)
    bn("bn1", 64)
    cin = 64
    for i, (n, width) in enumerate(zip(blocks, (64, 128, 256, 512))):
        for j in range(n):
            p = f"layer{i + 1}.{j}"
            cout = width * 4 if bottleneck else width
            if bottleneck:
                shapes[f"{p}.conv1.weight"] = (width, cin, 1, 1)
                shapes[f"{p}.conv2.weight"] = (width, width, 3, 3)
                shapes[f"{p}.conv3.weight"] = (cout, width, 1, 1)
                bn(f"{p}.bn1", width), bn(f"{p}.bn2", width), bn(f"{p}.bn3", cout)
            else:
                shapes[f"{p}.conv1.weight"] = (width, cin, 3, 3)
                shapes[f"{p}.conv2.weight"] = (width, width, 3, 3)
                bn(f"{p}.bn1", width), bn(f"{p}.bn2", width)
            if j == 0 and (i > 0 or cin != cout):
                shapes[f"{p}.downsample.0.weight"] = (cout, cin, 1, 1)
                bn(f"{p}.downsample.1", cout)
            cin = cout
    return shapes


def r3m_file(tmp_path, depth: int, seed: int = 0):
    """A checkpoint in R3M's layout with random weights: ``{'r3m': DataParallel state dict}``."""
    g = torch.Generator().manual_seed(seed)
    state = {}
    for name, shape in torchvision_resnet_shapes(depth).items():
        if name.endswith("num_batches_tracked"):
            state[f"module.convnet.{name}"] = torch.tensor(0)
        elif name.endswith("running_var"):
            state[f"module.convnet.{name}"] = torch.ones(shape)
        else:
            state[f"module.convnet.{name}"] = torch.randn(shape, generator=g) * 0.05
    state["module.lang_enc.model.weight"] = torch.randn(8, 8, generator=g)  # language heads: dropped
    state["module.lang_rew.0.weight"] = torch.randn(4, 8, generator=g)
    path = tmp_path / f"r3m_{depth}.pt"
    torch.save({"r3m": state}, path)
    return path


def frames(n: int = 3, size: int = 84, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, size, size, 3), dtype=np.uint8)


@pytest.mark.parametrize("depth,dim", [(18, 512), (50, 2048)])
def test_r3m_layout_loads_strictly_and_encodes(tmp_path, depth, dim):
    enc = load_encoder(f"r3m:{r3m_file(tmp_path, depth)}")
    dark_and_light = np.stack([np.zeros((84, 84, 3), np.uint8), np.full((84, 84, 3), 255, np.uint8), frames(1)[0]])
    f = enc(dark_and_light)
    assert f.shape == (3, dim) and f.dtype == np.float32 and np.isfinite(f).all()
    assert enc.name == f"r3m-resnet{depth}"
    # R3M's input: 84 × 84 resized to 256, centre-cropped to 224
    assert tuple(enc.preprocess(frames(1)).shape) == (1, 3, 224, 224)
    assert not np.allclose(f[0], f[1])  # different frames, different features


def test_r3m_depth_from_keys():
    assert resnet_depth({k: None for k in torchvision_resnet_shapes(18)}) == 18
    assert resnet_depth({k: None for k in torchvision_resnet_shapes(50)}) == 50


def test_r3m_bad_files_are_one_line_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_encoder(f"r3m:{tmp_path / 'missing.pt'}")
    torch.save({"model": {}}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="'r3m' state dict"):
        load_encoder(f"r3m:{tmp_path / 'other.pt'}")
    good = torch.load(r3m_file(tmp_path, 18), weights_only=True)
    del good["r3m"]["module.convnet.layer4.1.conv2.weight"]
    torch.save(good, tmp_path / "truncated.pt")
    with pytest.raises(ValueError, match="do not fit"):
        load_encoder(f"r3m:{tmp_path / 'truncated.pt'}")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable torch checkpoint"):
        load_encoder(f"r3m:{tmp_path / 'junk.pt'}")


class _Payload:
    def __reduce__(self):
        return (print, ("payload ran",))


def test_r3m_file_carrying_code_is_refused(tmp_path, capsys):
    torch.save({"r3m": _Payload()}, tmp_path / "evil.pt")
    with pytest.raises(ValueError, match="not a readable torch checkpoint"):
        load_encoder(f"r3m:{tmp_path / 'evil.pt'}")
    assert "payload ran" not in capsys.readouterr().out


def test_unknown_encoder_names_the_choices():
    with pytest.raises(ValueError, match="efficientnet-lite0, r3m:PATH"):
        load_encoder("resnet")


def test_efficientnet_lite0_shipped_weights_classify_a_photo():
    """The registry package's ImageNet weights, strictly loaded into our definition (TF 'SAME'
    padding, (x − 127) / 128 input), name matplotlib's photo of Grace Hopper in uniform: a wrong
    padding, scaling or block order gives another class."""
    import cv2
    import matplotlib

    img = cv2.cvtColor(cv2.imread(matplotlib.get_data_path() + "/sample_data/grace_hopper.jpg"), cv2.COLOR_BGR2RGB)
    enc = load_encoder("efficientnet-lite0", size=224)
    net = enc._features.__self__
    with torch.no_grad():
        top = net(enc.preprocess(img[None])).softmax(-1)[0].topk(3).indices.tolist()
    assert top[0] == 652  # ImageNet "military uniform"
    f = enc(np.stack([img[:200, :200], img[-200:, -200:]]))
    assert f.shape == (2, 1280) and np.isfinite(f).all()


def test_encoder_refuses_frames_of_the_wrong_shape():
    enc = load_encoder("efficientnet-lite0")
    with pytest.raises(ValueError, match="uint8 N x H x W x 3"):
        enc(np.zeros((2, 84, 84), np.uint8))
    with pytest.raises(ValueError, match="uint8 N x H x W x 3"):
        enc(np.zeros((2, 84, 84, 3), np.float32))


def test_folded_encoder_gives_the_networks_features():
    """The network with its batch norms folded computes what the modules do, at each input size
    (its padding is worked out per size) and for any batch size."""
    enc = load_encoder("efficientnet-lite0", size=42)
    frames = np.random.default_rng(0).integers(0, 255, (5, 84, 84, 3), dtype=np.uint8)
    folded = enc(frames)
    enc.folded = False
    eager = enc(frames)
    assert np.abs(folded - eager).max() < 1e-4 and np.abs(eager).mean() > 0.1
    enc.folded = True
    assert np.abs(enc(frames[:1])[0] - eager[0]).max() < 1e-4
    other = load_encoder("efficientnet-lite0")  # as recorded: 84 px and 60 px folded apart
    small = frames[:2, :60, :60]
    got = other(small)
    other.folded = False
    assert np.abs(got - other(small)).max() < 1e-4
