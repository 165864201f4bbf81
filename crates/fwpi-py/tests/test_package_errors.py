"""The exception hierarchy: every error of fwpi an fwpi.FwpiError (a ValueError), with what a
caller branches on (the field of a spec, the file, line and column of data), I/O errors as
OSErrors and refused sizes as MemoryErrors."""

import json
import pickle

import numpy as np
import pytest

import fwpi

ONE_TRANSITION = {"target": ([[0.0, 0.0]], [[0.0]], [[0.0, 0.0]])}


def test_the_classes_form_one_tree_rooted_at_a_value_error():
    assert issubclass(fwpi.FwpiError, ValueError)
    for cls in (fwpi.DataError, fwpi.SpecError, fwpi.FileError, fwpi.TooLargeError):
        assert issubclass(cls, fwpi.FwpiError), cls
    assert issubclass(fwpi.FileError, OSError)
    assert issubclass(fwpi.MissingFileError, FileNotFoundError)
    assert issubclass(fwpi.MissingFileError, fwpi.FileError)
    assert issubclass(fwpi.FilePermissionError, PermissionError)
    assert issubclass(fwpi.TooLargeError, MemoryError)
    assert fwpi.FwpiError.__module__ == "fwpi"


def test_a_missing_agent_file_is_a_file_not_found_error_and_an_fwpi_error(tmp_path):
    missing = tmp_path / "no-such-agent.json"
    with pytest.raises(FileNotFoundError) as caught:
        fwpi.Agent.load(str(missing))
    e = caught.value
    assert isinstance(e, fwpi.MissingFileError) and isinstance(e, ValueError)
    assert e.errno == 2 and e.filename == str(missing)
    assert str(e).startswith(str(missing)), str(e)
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is type(e) and back.filename == e.filename and str(back) == str(e)


def test_an_unwritable_path_is_a_file_error(tmp_path):
    agent = fwpi.learn(fwpi.simulate("mountain-car", samples=[10, 10, 10]), fwpi.spec("mountain-car"),
                       "target")
    with pytest.raises(fwpi.FileError) as caught:
        agent.save(str(tmp_path / "no" / "such" / "agent.json"))
    assert isinstance(caught.value, OSError) and "does not exist" in str(caught.value)


def test_a_misspelt_field_of_a_dict_spec_is_named_by_its_path():
    spec = fwpi.spec("mountain-car")
    spec["learn"]["policy_iteration"]["gama"] = 0.9
    with pytest.raises(fwpi.SpecError) as caught:
        fwpi.learn(ONE_TRANSITION, spec, "target")
    e = caught.value
    assert e.field == "learn.policy_iteration.gama"
    assert "learn.policy_iteration.gama" in str(e) and "unknown field" in str(e)
    # No position in JSON text the user never wrote.
    assert "line" not in str(e) and e.line is None and e.file is None
    spec = fwpi.spec("mountain-car")
    spec["state"][1]["scael"] = 1.0
    with pytest.raises(fwpi.SpecError) as caught:
        fwpi.learn(ONE_TRANSITION, spec, "target")
    assert caught.value.field == "state[1].scael"


def test_a_misspelt_field_of_a_spec_file_has_its_path_and_position(tmp_path):
    spec = fwpi.spec("mountain-car")
    spec["learn"]["policy_iteration"]["gama"] = 0.9
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec, indent=2))
    with pytest.raises(fwpi.SpecError) as caught:
        fwpi.learn(ONE_TRANSITION, str(path), "target")
    e = caught.value
    assert e.field == "learn.policy_iteration.gama" and e.file == str(path)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1) if '"gama"' in text)
    assert e.line == line and e.column > 0
    assert str(e).startswith(f"{path}, line {line}, column ")


def test_a_spec_that_fails_its_check_is_a_spec_error(shipped_csv):
    spec = fwpi.spec("mountain-car")
    spec["learn"]["policy_iteration"]["gamma"] = 1.0
    with pytest.raises(fwpi.SpecError, match="γ = 1"):
        fwpi.learn(shipped_csv, spec, "target")
    spec = fwpi.spec("mountain-car")
    spec["state"][0]["low"] = float("nan")
    with pytest.raises(fwpi.SpecError) as caught:
        fwpi.learn(ONE_TRANSITION, spec, "target")
    assert caught.value.field == "state[0].low"


def test_a_bad_entry_of_a_data_file_has_its_file_line_and_column(shipped_csv, tmp_path):
    lines = shipped_csv.read_text().splitlines()
    parts = lines[3].split(",")
    parts[2] = "abc"
    lines[3] = ",".join(parts)
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(fwpi.DataError) as caught:
        fwpi.learn(str(path), fwpi.spec("mountain-car"), "target")
    e = caught.value
    assert (e.file, e.line, e.column) == (str(path), 4, "velocity")
    assert isinstance(e, ValueError)
    back = pickle.loads(pickle.dumps(e))
    assert (back.file, back.line, back.column, str(back)) == (e.file, e.line, e.column, str(e))


def test_a_garbled_agent_file_is_a_data_error_with_its_position(tmp_path):
    path = tmp_path / "agent.json"
    path.write_text('{"version": 1,\n "target_type": }')
    with pytest.raises(fwpi.DataError) as caught:
        fwpi.Agent.load(str(path))
    e = caught.value
    assert (e.file, e.line, e.column) == (str(path), 2, 17)


def test_a_size_that_cannot_be_held_is_a_memory_error():
    with pytest.raises(MemoryError) as caught:
        fwpi.simulate("mountain-car", samples=[10**12, 1, 1])
    e = caught.value
    assert isinstance(e, fwpi.TooLargeError) and isinstance(e, ValueError)
    assert e.bytes > 1e14 and "bytes" in str(e)


def test_bad_arguments_are_fwpi_errors():
    x = np.zeros((3, 1))
    with pytest.raises(fwpi.FwpiError, match="same non-zero length"):
        fwpi.FleetGP.fit([], [])
    with pytest.raises(fwpi.FwpiError, match="^seed"):
        fwpi.FleetGP.fit([x], [np.zeros(3)], seed=-1)


def test_a_spec_file_that_is_not_json_is_a_spec_error_at_its_position(tmp_path):
    path = tmp_path / "spec.json"
    path.write_text('{\n  "state": [,\n}')
    with pytest.raises(fwpi.SpecError) as caught:
        fwpi.learn(ONE_TRANSITION, str(path), "target")
    e = caught.value
    assert (e.file, e.line, e.column) == (str(path), 2, 13)
    assert str(e).startswith(f"{path}, line 2, column 13: ")


def test_a_bad_entry_of_an_array_names_its_column():
    states = np.zeros((5, 2))
    states[3, 1] = 1e308
    data = {"target": (states, np.zeros((5, 1)), np.zeros((5, 2)))}
    with pytest.raises(fwpi.DataError) as caught:
        fwpi.learn(data, fwpi.spec("mountain-car"), "target")
    assert caught.value.column == "velocity" and "transition 3" in str(caught.value)


def test_a_missing_data_file_is_a_file_not_found_error(tmp_path):
    missing = tmp_path / "no-such-data.csv"
    with pytest.raises(FileNotFoundError) as caught:
        fwpi.learn(str(missing), fwpi.spec("mountain-car"), "target")
    assert isinstance(caught.value, fwpi.FwpiError) and caught.value.filename == str(missing)


@pytest.mark.parametrize("field, value", [("learn.lookahead", 9), ("state[0].name", "a b"),
                                          ("action.grid[2]", [99.0])])
def test_a_spec_refused_by_its_check_names_the_field(shipped_csv, field, value):
    spec = fwpi.spec("mountain-car")
    parent, key = spec, None
    for part in field.replace("[", ".").replace("]", "").split("."):
        if key is not None:
            parent = parent[key]
        key = int(part) if part.isdigit() else part
    parent[key] = value
    with pytest.raises(fwpi.SpecError) as caught:
        fwpi.learn(shipped_csv, spec, "target")
    assert caught.value.field == field and field in str(caught.value)
