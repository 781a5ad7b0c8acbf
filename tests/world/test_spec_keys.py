"""Scene specs refuse keys their kind does not know (study.world.specs.SCHEMAS), and read image_size as every
other input does; every shipped spec still loads."""
import pytest

from study.errors import InputError
from study.world.specs import load_spec, scenes_dir


@pytest.mark.parametrize("spec", sorted(p.name for p in scenes_dir().glob("*.toml")))
def test_every_shipped_spec_loads(spec):
    load_spec(scenes_dir() / spec)


@pytest.mark.parametrize("extra, where", [
    ("colour = 3\n", r"unknown key 'colour' \(known: camera, image_size"),
    ("[views]\ncount = 4\ntilt = 3\n", r"\.views: unknown key 'tilt' \(known: aim_jitter_px"),
    ("[rectangle]\na = 300\nb = 200\ncolor = 1\n", r"\.rectangle: unknown key 'color' \(known: a, b\)"),
])
def test_unknown_keys_are_refused(tmp_path, extra, where):
    text = 'kind = "calibration_sequence"\nseed = 1\n' + extra
    if "[rectangle]" not in extra:
        text += "[rectangle]\na = 300\nb = 200\n"
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(InputError, match=where):
        load_spec(p)


def test_image_size_is_read_as_everywhere(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('kind = "calibration_sequence"\nseed = 1\nimage_size = [768.0, 576]\n[rectangle]\na = 3\nb = 2\n')
    assert load_spec(p).image_size == (768, 576)
    p.write_text('kind = "calibration_sequence"\nseed = 1\nimage_size = [768.5, 576]\n[rectangle]\na = 3\nb = 2\n')
    with pytest.raises(InputError, match="image_size: expected \\[W, H\\], two positive integers"):
        load_spec(p)
