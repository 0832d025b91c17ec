import pytest

from i2xtraj.__main__ import main


def test_every_command_has_help(capsys):
    for command in ("train", "evaluate", "export"):
        with pytest.raises(SystemExit) as done:
            main([command, "--help"])
        assert done.value.code == 0
        assert "--data" in capsys.readouterr().out


def test_a_missing_data_folder_is_a_clear_error_not_a_traceback(tmp_path, capsys):
    code = main(["train", "--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "run"), "--quiet"])
    assert code == 1
    assert "no such folder" in capsys.readouterr().err
