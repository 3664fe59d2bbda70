import os

from halo_vrp.bench.provenance import STARTED, header, relative_command


def test_commands_name_no_machine_folders(tmp_path, monkeypatch):
    data = tmp_path / "sets"
    data.mkdir()
    monkeypatch.chdir(tmp_path / "sets")
    command = f"halo bench offline --data {data} --output-dir /no/such/place"
    # an existing absolute path becomes relative; one that does not exist is left alone
    assert relative_command(command) == "halo bench offline --data . --output-dir /no/such/place"
    lines = header(command)
    assert lines[0] == f"Command: `{relative_command(command)}`"
    assert lines[2].startswith(f"Commit: `{STARTED}`")
    assert os.path.isabs(str(data))
