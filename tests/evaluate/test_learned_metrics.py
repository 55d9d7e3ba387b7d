"""Learned metrics through the real loading path, on tiny random CLIP / ViT / VGG weights saved to
a temporary folder (no network): availability reporting and the metrics' basic properties."""

import numpy as np
import pytest
import torch

from pfavatar.evaluate.identity import CLIP_MEAN, CLIP_STD, identity_scores, preprocess
from pfavatar.evaluate.metrics import evaluate_views, vgg16_features
from pfavatar.evaluate.models import EvaluateConfig, load_networks


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    from safetensors.torch import save_file
    from transformers import CLIPConfig, CLIPModel, CLIPTokenizer, ViTConfig, ViTModel

    from pfavatar.diffusion.builtin import write_clip_vocab

    root = tmp_path_factory.mktemp("weights")
    torch.manual_seed(0)
    (root / "vocab").mkdir()
    write_clip_vocab(root / "vocab", vocab_size=514)
    tokenizer = CLIPTokenizer.from_pretrained(root / "vocab", model_max_length=77)
    vocab = len(tokenizer)
    clip = CLIPModel(CLIPConfig(
        text_config=dict(hidden_size=32, intermediate_size=37, num_attention_heads=4, num_hidden_layers=2,
                         vocab_size=vocab, bos_token_id=vocab - 2, eos_token_id=vocab - 1, pad_token_id=vocab - 1),
        vision_config=dict(hidden_size=32, intermediate_size=37, num_attention_heads=4, num_hidden_layers=2,
                           image_size=32, patch_size=8),
        projection_dim=16))
    clip.save_pretrained(root / "clip")
    tokenizer.save_pretrained(root / "clip")
    ViTModel(ViTConfig(hidden_size=32, intermediate_size=37, num_attention_heads=4, num_hidden_layers=2, image_size=32,
                       patch_size=8), add_pooling_layer=False).save_pretrained(root / "dino")
    (root / "lpips").mkdir()
    save_file({f"features.{k}": v.contiguous() for k, v in vgg16_features().state_dict().items()},
              root / "lpips" / "vgg16.safetensors")
    return root


def _person(shift: int = 0) -> np.ndarray:
    """A white 64 x 48 image with a coloured figure (a face at the top), moved right by `shift` px."""
    img = np.ones((64, 48, 3), np.float32)
    y, x = np.mgrid[:64, :48]
    img[(y > 20) & (abs(x - 24 - shift) < 8)] = (0.8, 0.2, 0.1)
    img[(y - 12) ** 2 + (x - 24 - shift) ** 2 < 36] = (0.9, 0.7, 0.6)
    return img


def _keypoints(shift: int = 0) -> np.ndarray:
    kp = np.zeros((18, 3))
    for i, (x, y) in {0: (24, 12), 14: (22, 10), 15: (26, 10), 16: (20, 11), 17: (28, 11), 2: (16, 20), 5: (32, 20)}.items():
        kp[i] = (x + shift, y, 1.0)
    return kp


def test_unset_and_missing_weights_are_reported_not_fatal(tmp_path):
    nets = load_networks(EvaluateConfig(dino_path=str(tmp_path / "nowhere")))
    assert nets.clip is None and nets.dino is None and nets.lpips is None
    assert "evaluate.clip_path" in nets.unavailable["clip"] and "evaluate.dino_path" in nets.unavailable["dino"]
    assert "evaluate.lpips_path" in nets.unavailable["lpips"]
    bad = tmp_path / "empty"; bad.mkdir()
    assert "cannot load" in load_networks(EvaluateConfig(clip_path=str(bad)), families=("clip",)).unavailable["clip"]
    scores = identity_scores(nets, [{"image": _person(), "keypoints": _keypoints(), "prompt": "a", "head_prompt": "b"}],
                             [{"image": _person(), "keypoints": _keypoints()}], EvaluateConfig())
    assert scores["clip_i"] == {"body": None, "head": None} and scores["dino"]["head"] is None


def test_identity_metrics_properties(weights):
    cfg = EvaluateConfig(clip_path=str(weights / "clip"), dino_path=str(weights / "dino"), head_min_face_px=4)
    nets = load_networks(cfg, families=("clip", "dino"))
    assert nets.unavailable == {}
    photo = {"image": _person(), "keypoints": _keypoints()}
    same = identity_scores(nets, [{**photo, "prompt": "a photo", "head_prompt": "a face"}], [photo], cfg)
    for key in ("clip_i", "dino"):
        assert same[key]["body"] == pytest.approx(1.0, abs=1e-5) and same[key]["head"] == pytest.approx(1.0, abs=1e-5)
    assert same["counts"]["head"] == {"generated": 1, "album": 1}
    # CLIP-T is the raw cosine of the image and its prompt (not CLIPScore's max(100 cos, 0)): CLIP's own
    # image-text logit over its logit scale, on the same pixels
    model, tokenizer = nets.clip
    size = model.config.vision_config.image_size
    pixels = preprocess([photo["image"]], size, size, CLIP_MEAN, CLIP_STD, model.device)
    tok = tokenizer(["a photo"], padding=True, return_tensors="pt")
    with torch.no_grad():
        logit = model(input_ids=tok.input_ids, attention_mask=tok.attention_mask, pixel_values=pixels).logits_per_image[0, 0]
    assert same["clip_t"]["body"] == pytest.approx(float(logit / model.logit_scale.exp().detach()), abs=1e-5)
    reworded = identity_scores(nets, [{**photo, "prompt": "zzz qqq", "head_prompt": "a face"}], [photo], cfg)
    assert reworded["clip_t"]["body"] != pytest.approx(same["clip_t"]["body"], abs=1e-4)  # it reads the prompt
    other = np.random.default_rng(0).random((64, 48, 3)).astype(np.float32)
    diff = identity_scores(nets, [{"image": other, "keypoints": None, "prompt": "a photo"}], [photo], cfg)
    assert diff["clip_i"]["body"] < same["clip_i"]["body"] and diff["dino"]["body"] < same["dino"]["body"]
    assert diff["clip_i"]["head"] is None  # no keypoints: no head crop


def test_lpips_properties(weights):
    nets = load_networks(EvaluateConfig(lpips_path=str(weights / "lpips")), families=("lpips",))
    assert nets.unavailable == {}
    alpha = np.ones((64, 48), np.float32)
    gt = [(_person(), alpha)]
    same = evaluate_views([(_person(), alpha)], gt, nets.lpips)
    near = evaluate_views([(_person(2), alpha)], gt, nets.lpips)
    far = evaluate_views([(_person(6), alpha)], gt, nets.lpips)
    assert same["mean"]["lpips"] == pytest.approx(0.0, abs=1e-6) and same["puzzle"]["lpips"] == pytest.approx(0.0, abs=1e-6)
    assert 0 < near["mean"]["lpips"] < far["mean"]["lpips"]
    assert near["mean"]["psnr"] > far["mean"]["psnr"] and near["puzzle"]["ssim"] > far["puzzle"]["ssim"]
