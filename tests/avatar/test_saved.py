"""Reading a saved avatar back: every reader (render, try-on, evaluation, animation, reenactment)
gets the same checks on the checkpoint's recorded body."""

import json

import pytest

from pfavatar.avatar.saved import avatar_body, load_avatar
from pfavatar.body.config import BodyConfig
from pfavatar.errors import InputError


def _folder(tmp_path, extra):
    (tmp_path / "avatar.json").write_text(json.dumps({"extra": extra}))
    return tmp_path


def test_a_checkpoint_without_a_body_names_the_file(tmp_path):
    with pytest.raises(InputError, match=r"avatar\.json: no fitted body in the checkpoint"):
        load_avatar(_folder(tmp_path, {}))


def test_another_body_model_is_refused(tmp_path):
    folder = _folder(tmp_path, {"body": {"model": "smplx", "shape": {}, "canonical": {}}})
    with pytest.raises(InputError, match="made with body model 'smplx', body.model is 'anny'"):
        avatar_body(folder / "avatar.json", BodyConfig())


def test_unreadable_metadata_names_the_file(tmp_path):
    (tmp_path / "avatar.json").write_text("{not json")
    with pytest.raises(InputError, match=r"avatar\.json: cannot read"):
        load_avatar(tmp_path)
