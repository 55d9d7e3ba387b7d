import json
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer

import numpy as np
import pytest

from pfavatar.preprocess.captions import CaptionsConfig, compose, framing_phrase, load_overrides, make_captioner, view_phrase
from pfavatar.preprocess.crops import CropsConfig, crop_keypoints, head_box
from pfavatar.errors import InputError


def body(points: dict[int, tuple[float, float]]) -> np.ndarray:
    kp = np.zeros((18, 3))
    for i, (x, y) in points.items():
        kp[i] = x, y, 1.0
    return kp


FRONT = body({0: (100, 50), 14: (95, 45), 15: (105, 45), 16: (88, 50), 17: (112, 50), 1: (100, 80), 2: (80, 80),
              5: (120, 80), 8: (88, 160), 11: (112, 160), 10: (88, 300), 13: (112, 300)})


def test_view_phrases():
    assert view_phrase(FRONT, 0.45) == "front view"
    back = FRONT.copy()
    back[[0, 14, 15, 16, 17], 2] = 0
    back[[2, 5], 0] = back[[5, 2], 0]  # right shoulder now on the image right
    assert view_phrase(back, 0.45) == "back view"
    side = body({0: (100, 50), 15: (104, 45), 17: (96, 50), 1: (100, 80), 2: (98, 80), 5: (102, 80), 8: (100, 160)})
    assert view_phrase(side, 0.45) == "left side view"


def test_framing_phrases():
    assert framing_phrase(FRONT, "photo") == "full body"
    knees = FRONT.copy()
    knees[[10, 13], 2] = 0
    knees[9] = 88, 230, 1
    assert framing_phrase(knees, "photo") == "knees up"
    upper = FRONT.copy()
    upper[[8, 10, 11, 13], 2] = 0
    assert framing_phrase(upper, "photo") == "upper body"
    assert framing_phrase(FRONT, "head") == "face close-up"


def test_caption_composition():
    cap = compose(CaptionsConfig(), "man", ["denim jacket"], FRONT, "photo")
    assert cap == "a photo of sks man, denim jacket, front view, full body"


def test_overrides_file(tmp_path):
    (tmp_path / "c.yaml").write_text("IMG_1.jpg: custom one\nIMG_2: custom two\n")
    assert load_overrides(tmp_path / "c.yaml") == {"IMG_1": "custom one", "IMG_2": "custom two"}
    assert load_overrides(tmp_path / "absent.yaml") == {}
    (tmp_path / "bad.yaml").write_text("- a\n- b\n")
    with pytest.raises(InputError, match="bad.yaml: must map image names"):
        load_overrides(tmp_path / "bad.yaml")


def test_openai_compatible_captioner_against_a_local_server():
    seen = {}

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):
            seen["path"] = self.path
            seen["body"] = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
            reply = json.dumps({"choices": [{"message": {"content": "red coat, black boots"}}]}).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.end_headers()
            self.wfile.write(reply)

        def log_message(self, *args):
            pass

    server = HTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        cfg = CaptionsConfig(captioner="openai", endpoint=f"http://127.0.0.1:{server.server_port}/v1", model="vlm")
        text = make_captioner(cfg).describe(np.zeros((32, 32, 3), np.uint8))
    finally:
        server.shutdown()
    assert text == "red coat, black boots"
    assert seen["path"] == "/v1/chat/completions" and seen["body"]["model"] == "vlm"
    content = seen["body"]["messages"][0]["content"]
    assert content[1]["image_url"]["url"].startswith("data:image/png;base64,")


def test_head_box_and_crop_keypoints():
    box = head_box(FRONT, 200, 320, CropsConfig())
    assert box is not None
    x0, y0, side = box
    assert x0 <= 88 and x0 + side >= 112 and y0 <= 45
    kp = crop_keypoints(FRONT, x0, y0, side, 512)
    assert kp[0, 2] == 1 and 0 <= kp[0, 0] < 512
    assert kp[13, 2] == 0  # the ankle is far outside the head crop
    no_face = FRONT.copy()
    no_face[[0, 14, 15, 16, 17], 2] = 0
    assert head_box(no_face, 200, 320, CropsConfig()) is None
