"""build_extension.py --with-embreex: a validated zip per platform whose embreex wheel can be
fetched, each declaring and bundling its own platform's wheel only; a platform whose wheel cannot
be fetched is one warning line and left out."""

from __future__ import annotations

import shutil
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("bpy")  # the extension CLI ships inside PyPI bpy

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "blender_scripts"))
import build_extension  # noqa: E402

sys.path.pop(0)

pytestmark = pytest.mark.bpy

CACHE = REPO / "build" / "wheels"


def cached_wheel(platform: str) -> Path:
    """The cached embreex wheel of ``platform`` (skips the test where it is not cached)."""
    pattern = build_extension.EMBREEX_PLATFORMS[platform][1]
    found = sorted(CACHE.glob(f"embreex-4.4.0.post1-cp311-cp311-{pattern}"))
    if not found:
        pytest.skip(f"embreex wheel for {platform} not cached (build with --with-embreex once)")
    return found[-1]


def test_a_platform_without_a_wheel_is_a_warning_and_the_others_are_built(
    tmp_path, monkeypatch, capsys
):
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copy2(cached_wheel("linux-x64"), cache)
    monkeypatch.setattr(build_extension, "pip_download", lambda tag, folder: False)  # offline
    zips = build_extension.build(tmp_path / "dist", True, ["linux-x64", "windows-x64"], cache)
    assert [z.name for z in zips] == ["analytic_spheres-0.1.0-embreex-linux_x64.zip"]
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "warning: no embreex wheel could be fetched for windows-x64 (win_amd64): its zip is "
        "not built"
    ]
    with pytest.raises(build_extension.BuildError, match="no embreex wheel"):
        build_extension.build(tmp_path / "none", True, ["windows-x64"], cache)


def test_every_platform_gets_its_own_zip_and_wheel(tmp_path):
    platforms = list(build_extension.EMBREEX_PLATFORMS)
    wheels = {platform: cached_wheel(platform) for platform in platforms}
    zips = build_extension.build(tmp_path, True, platforms, CACHE)
    assert sorted(z.name for z in zips) == sorted(
        f"analytic_spheres-0.1.0-embreex-{p.replace('-', '_')}.zip" for p in platforms
    )
    for platform, path in zip(platforms, zips, strict=True):
        build_extension.check_split_zip(path, platform, wheels[platform])  # raises if not
        names = zipfile.ZipFile(path).namelist()
        assert [n for n in names if n.endswith(".whl")] == [f"wheels/{wheels[platform].name}"]


def test_a_zip_with_another_platforms_wheel_is_refused(tmp_path):
    linux = cached_wheel("linux-x64")
    (path,) = build_extension.build(tmp_path, True, ["linux-x64"], CACHE)
    with pytest.raises(build_extension.BuildError, match="expected platform windows-x64"):
        build_extension.check_split_zip(path, "windows-x64", linux)


def test_the_default_build_stays_one_portable_zip(tmp_path):
    (path,) = build_extension.build(tmp_path, False, [], CACHE)
    assert path.name == "analytic_spheres-0.1.0.zip"
    names = zipfile.ZipFile(path).namelist()
    manifest = zipfile.ZipFile(path).read("blender_manifest.toml").decode()
    assert not any(n.endswith(".whl") for n in names) and "platforms" not in manifest
