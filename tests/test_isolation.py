"""The test session's own disk cache: nothing goes to the user's home."""

from pathlib import Path

from simulators.dem import config, medium


def test_caches_are_in_the_session_tmp_dir(private_cache):
    home = Path.home() / ".cache" / "shaker-daq"
    for folder in (config.cache_dir(), medium.cache_dir()):
        assert Path(folder).is_relative_to(private_cache), folder
        assert not Path(folder).is_relative_to(home), folder
