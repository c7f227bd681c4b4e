"""The network: plain-XML sources built by netconvert into a cache keyed by their hash."""

import shutil

from runtime.scenarios.sumo_crosswalk import network


def test_the_build_is_cached_and_rebuilt_only_when_a_source_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMERLA_CACHE", str(tmp_path / "cache"))
    sources = tmp_path / "sources"
    shutil.copytree(network.SOURCES_DIR, sources)
    for name in ("NODES", "EDGES", "CONNECTIONS", "PROGRAMS"):
        monkeypatch.setattr(network, name, sources / getattr(network, name).name)
    first = network.network_path()
    assert first.is_file() and first.parent.parent == tmp_path / "cache" / "sumo"
    assert "<crossing" in first.read_text() or 'function="crossing"' in first.read_text()
    stamp = first.stat().st_mtime_ns
    assert network.network_path() == first and first.stat().st_mtime_ns == stamp  # not rebuilt
    assert [p.name for p in first.parent.iterdir()] == ["crosswalk.net.xml"]  # no temporary left
    programs = sources / "crosswalk.tll.xml"
    programs.write_text(programs.read_text().replace('duration="5" state="rrG"', 'duration="6" state="rrG"'))
    second = network.network_path()
    assert second != first and second.is_file() and 'duration="6"' in second.read_text()


def test_a_broken_source_is_a_build_error_with_netconverts_message(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMERLA_CACHE", str(tmp_path / "cache"))
    broken = tmp_path / "broken.edg.xml"
    broken.write_text('<edges><edge id="in" from="W" to="NOWHERE"/></edges>')
    monkeypatch.setattr(network, "EDGES", broken)
    try:
        network.network_path()
    except network.NetworkBuildError as exc:
        assert "netconvert failed" in str(exc) and "NOWHERE" in str(exc)
    else:
        raise AssertionError("a broken source built")
    assert not any(p.name.endswith(".net.xml") for p in (tmp_path / "cache").rglob("*"))
