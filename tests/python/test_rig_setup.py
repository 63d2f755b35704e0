"""Setting a rig up through the Python client: show a frame and hold the rig,
preview what the camera sees, find the exposure (issue 29, section 3)."""

import numpy as np
import pytest

import sltune

RIG = "sim:board"


def test_preview_of_a_white_frame(client):
    preview = client.preview(RIG)
    assert preview.png[:8] == b"\x89PNG\r\n\x1a\n"
    assert preview.histogram.sum() == preview.width * preview.height
    assert 0 <= preview.black_level < preview.white_level <= 1
    assert preview.focus >= 0 and 0 < preview.lit_fraction <= 1
    assert "white, shown for this preview" in preview.shown
    assert client.preview(RIG, png=False).png == b""


def test_a_show_holds_the_frame_and_the_preview_sees_it(client):
    with client.show(RIG, "checker", square=32, timeout=60) as show:
        assert show.holder.startswith("rig-show-")
        assert show.frame == "checker of 32 px squares"
        seen = client.preview(RIG, png=False)
        assert "shown by a rig show (" + show.holder + ")" in seen.shown
        assert 0.1 < seen.lit_fraction < 0.9  # about half the squares lit
    gray = client.show(RIG, "gray", level=0.25, timeout=0.5)
    assert gray.wait() is True  # ended by its timeout


def test_exposure_search_and_bad_values(client):
    found = client.exposure(RIG, find=True)
    assert 0.80 <= found.white_level <= 0.90 and found.saturated_fraction < 0.001
    assert found.min_us <= found.exposure_us <= found.max_us
    assert '"exposure"' in found.keep and len(found.steps) >= 1
    with pytest.raises(sltune.InvalidArgument, match=r"exposure_us must be in \(0, 1e\+09\], got -1"):
        client.exposure(RIG, exposure_us=-1)
    with pytest.raises(sltune.InvalidArgument, match="exposure_us"):
        client.exposure(RIG, exposure_us=float("nan"))
    with pytest.raises(sltune.InvalidArgument, match="the camera's range"):
        client.exposure(RIG, exposure_us=found.max_us * 10)
    with pytest.raises(ValueError, match="frame must be one of"):
        client.preview(RIG, "purple")
