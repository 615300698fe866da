"""Seeded generators of corrupted user files for the fuzz tests.

Every generated case carries at least one real defect (missing or wrong-typed field, NaN, text
in a number, out-of-range value, broken syntax, empty file, bad bytes); BOM and CRLF are only
added on top of a defect, since on their own they are legitimate encodings.
"""

from __future__ import annotations

import copy
import json
import random
import re

# values invalid for every field of a propeller JSON (0.0 is not here: r/R = 0 is a legal
# station position)
BAD_VALUES = [None, "abc", "", [], {}, True, float("nan"), float("inf"), -1.0, 1e308, -1e308,
              "1.5e3x", [1, 2], {"a": 1}]


def _set_path(doc, path, value):
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value


def _del_path(doc, path):
    target = doc
    for key in path[:-1]:
        target = target[key]
    del target[path[-1]]


def _leaf_paths(doc, prefix=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaf_paths(v, (*prefix, k))
    elif isinstance(doc, list) and doc and not isinstance(doc[0], (int, float)):
        for i, v in enumerate(doc):
            yield from _leaf_paths(v, (*prefix, i))
    else:
        yield prefix


REQUIRED_PROPELLER_PATHS = [("format",), ("format_version",), ("diameter_m",), ("hub_ratio",),
                            ("blades",), ("stations",), ("sections",),
                            ("sections", "r_over_R"), ("sections", "chord_m"),
                            ("sections", "twist_deg"), ("stations", 0, "r_over_R")]


def corrupt_propeller(valid: dict, rng: random.Random) -> bytes:
    """A corrupted propeller JSON document as bytes."""
    doc = copy.deepcopy(valid)
    kind = rng.choice(["delete", "retype", "retype", "array", "syntax", "empty", "bytes",
                       "toplevel", "station"])
    if kind == "delete":
        _del_path(doc, rng.choice(REQUIRED_PROPELLER_PATHS))
    elif kind == "retype":
        path = rng.choice([p for p in _leaf_paths(doc) if p[0] not in ("name", "design")])
        _set_path(doc, path, rng.choice(BAD_VALUES))
    elif kind == "array":
        key = rng.choice(["r_over_R", "chord_m", "twist_deg"])
        arr = doc["sections"][key]
        op = rng.choice(["nan", "text", "short", "huge", "negative", "nested"])
        i = rng.randrange(len(arr))
        if op == "nan":
            arr[i] = float("nan")
        elif op == "text":
            arr[i] = "x"
        elif op == "short":
            del arr[i]
        elif op == "huge":
            arr[i] = 1e300
        elif op == "negative":
            arr[i] = -abs(arr[i]) - 1.0 if key != "twist_deg" else -1e3
        else:
            arr[i] = [arr[i]]
    elif kind == "station":
        st = doc["stations"][rng.randrange(len(doc["stations"]))]
        choice = rng.choice(["missing_csv", "bad_re", "no_airfoil", "unsorted"])
        if choice == "missing_csv":
            st["polar_csv"] = "does_not_exist.csv"
        elif choice == "bad_re":
            st["re"] = rng.choice([-5.0, 0.0, "high", 1e30])
        elif choice == "no_airfoil":
            st.pop("polar_csv", None)
            st.pop("airfoil", None)
        else:
            doc["stations"].reverse()
    text = json.dumps(doc, indent=1)
    if kind == "syntax":
        cut = rng.randrange(1, len(text) - 1)
        if rng.random() < 0.5:
            text = text[:cut]  # truncated document
        else:  # break a key/value separator after the cut point
            colon = text.find(":", cut)
            colon = colon if colon >= 0 else text.rfind(":")
            text = text[:colon] + rng.choice([" ", ",", "::", "\x00"]) + text[colon + 1:]
    elif kind == "empty":
        text = rng.choice(["", " ", "\n", "null", "[]", "42", '"x"'])
    elif kind == "toplevel":
        text = json.dumps([doc])
    data = text.encode()
    if kind == "bytes":
        data = data[: len(data) // 2] + b"\xff\xfe\x80" + data[len(data) // 2:]
    if rng.random() < 0.2:
        data = data.replace(b"\n", b"\r\n")
    if rng.random() < 0.2:
        data = b"\xef\xbb\xbf" + data
    return data


MISSION_NUMERIC = ["step", "altitude_m", "velocity_mps", "thrust_N"]
MISSION_BAD_NUMBERS = ["nan", "NaN", "abc", "1,5", "", "inf", "-inf", "1e400", "--3", "0x10",
                       "12..5"]


def corrupt_mission(valid_csv: str, rng: random.Random) -> bytes:
    """A corrupted mission CSV (see missions/README.md for the valid format) as bytes."""
    lines = [ln for ln in valid_csv.splitlines() if ln and not ln.startswith("#")]
    header = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:]]
    kind = rng.choice(["drop_column", "bad_number", "bad_number", "speed", "thrust", "altitude",
                       "duplicate", "missing_step", "empty", "huge", "phase", "garbage",
                       "ragged", "duration"])
    col = {name: i for i, name in enumerate(header)}
    k = rng.randrange(len(rows))
    if kind == "drop_column":
        j = col[rng.choice(["step", "phase", "altitude_m", "velocity_mps", "thrust_N"])]
        header = header[:j] + header[j + 1:]
        rows = [r[:j] + r[j + 1:] for r in rows]
    elif kind == "bad_number":
        rows[k][col[rng.choice(MISSION_NUMERIC)]] = rng.choice(MISSION_BAD_NUMBERS)
    elif kind == "speed":
        rows[k][col["velocity_mps"]] = rng.choice(["0", "-47.3", "-0.001", "0.0"])
    elif kind == "thrust":
        rows[k][col["thrust_N"]] = rng.choice(["0", "-1000", "-1e-3"])
    elif kind == "altitude":
        rows[k][col["altitude_m"]] = rng.choice(["-1000", "25000", "1e9", "-600"])
    elif kind == "duplicate":
        rows.insert(k, list(rows[k]))
    elif kind == "missing_step":
        del rows[k if len(rows) > 1 else 0]
        if k == len(rows):  # removing the last step keeps a valid file: break numbering instead
            rows[0][col["step"]] = "0"
    elif kind == "huge":
        name = rng.choice(["velocity_mps", "thrust_N", "altitude_m"])
        rows[k][col[name]] = rng.choice(["1e12", "9.9e307", "123456789"])
    elif kind == "phase":
        rows[k][col["phase"]] = rng.choice(["", "   ", "taxi_unknown"])
    elif kind == "duration":
        header = [*header, "duration_s"]
        rows = [[*r, "60"] for r in rows]
        rows[k][-1] = rng.choice(["0", "-5", "x", "nan", "1e9"])
    text = "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"
    if kind == "empty":
        text = rng.choice(["", "\n", ",".join(header) + "\n", "#only a comment\n"])
    elif kind == "garbage":
        text = rng.choice(["\x00\x01\x02", "step;phase;altitude_m\n1;takeoff;0\n",
                           "<html></html>", '{"json": true}'])
    elif kind == "ragged":
        extra = rng.choice([",1,2,3", ",,,,,,,"])
        lines_out = text.splitlines()
        i = 1 + rng.randrange(len(lines_out) - 1)
        lines_out[i] += extra
        text = "\n".join(lines_out) + "\n"
    data = text.encode()
    if kind == "garbage" and rng.random() < 0.5:
        data = bytes(rng.randrange(256) for _ in range(200))
    if rng.random() < 0.2:
        data = data.replace(b"\n", b"\r\n")
    if rng.random() < 0.2:
        data = b"\xef\xbb\xbf" + data
    return data


#: hostile values for a numeric option
BAD_NUMBERS = ["nan", "inf", "-inf", "", "abc", "1e400", "0x1p3", "1,2"]
#: hostile values for a count option (workers, elements, generations)
BAD_COUNTS = ["0", "-1", "1.5", "", "x", "nan"]

#: options taking a list of numbers (``1,2`` is valid there)
LIST_OPTIONS = {"--velocity", "--J", "--rpm", "--beta75-deg", "--pitch-offset-deg"}
#: hostile --baseline values (kinds, levels, files)
BAD_BASELINES = ["", "fastest", "optimal=3", "levels", "levels=cruise=nan",
                 "levels=cruise=-5", "levels=cruise=1e9", "given", "given=/no/such/file.csv",
                 "given=/proc/self/status", "levels=climb=82%"]
#: hostile --levels values
BAD_LEVELS = ["", "=", "climb", "climb=", "climb=abc", "climb=inf", "climb=cruise,cruise=climb",
              "takeoff=2000", "climb=2000,climb=2100"]

#: (subcommand, the arguments every run needs, numeric options, count options)
OPTION_TARGETS = [
    ("analyze", ["--rpm", "2000", "--velocity", "50"],
     ["--rpm", "--altitude", "--beta75-deg", "--pitch-offset-deg", "--thrust-N",
      "--beta75-min-deg", "--beta75-max-deg"], []),
    ("analyze", ["--rpm", "2000"], ["--velocity", "--J"], []),
    ("schedule", ["MISSION", "--nogo", "none"],
     ["--rpm-min", "--rpm-max", "--beta75-min-deg", "--beta75-max-deg", "--tip-mach-max",
      "--max-rpm-step", "--max-pitch-step", "--reference-rpm"], ["--workers"]),
    ("campbell", [], ["--rpm-max", "--rpm-step", "--margin", "--E-GPa", "--density"],
     ["--elements"]),
    ("design", ["--pop", "4", "--gen", "1", "--seeds", "1", "--algorithms", "nsga2"], [],
     ["--workers", "--pop", "--gen", "--seeds"]),
]


def bad_option_cases(mission: str):
    """Every (label, argv) of one hostile value given to one option (the other arguments
    valid; the caller appends the output option)."""
    for command, base, numeric, counts in OPTION_TARGETS:
        base = [mission if a == "MISSION" else a for a in base]
        for option in numeric + counts:
            values = BAD_NUMBERS if option in numeric else BAD_COUNTS
            for value in values:
                if option in LIST_OPTIONS and value == "1,2":  # a valid list
                    continue
                rest = list(base)
                if option in rest:  # replace the option's valid value
                    i = rest.index(option)
                    del rest[i:i + 2]
                yield f"{command} {option} {value!r}", [command, *rest, f"{option}={value}"]
    yield "unknown option", ["schedule", mission, "--no-such-option"]
    yield "bad choice", ["schedule", mission, "--mode", "four"]
    yield "missing argument", ["analyze", "--velocity", "50"]
    for option in ("--beta75-deg", "--pitch-offset-deg"):
        yield f"{option} out of range", ["analyze", "--rpm", "2000", "--velocity", "50",
                                         option, "1e308"]
    yield "renamed --pitch-deg", ["analyze", "--rpm", "2000", "--velocity", "50",
                                  "--pitch-deg", "5"]
    for spec in BAD_BASELINES:
        yield f"--baseline {spec}", ["schedule", mission, "--nogo", "none", "--baseline", spec]
    for spec in BAD_LEVELS:
        yield f"--levels {spec}", ["schedule", mission, "--nogo", "none", "--levels", spec]
    yield "--mode with --baseline", ["schedule", mission, "--nogo", "none", "--mode", "both",
                                     "--baseline", "optimal"]
    yield "bad seed", ["design", "--seed", "-3"]


# ======================================================================== every surface
# Seeded generators for the other input surfaces, a harness that runs one case through the
# CLI and classifies its outcome, and the table of reliability figures
# (docs/reference/threat-model.md: `PYTHONPATH=src python tests/fuzz_inputs.py`).

BAD_TOML_NUMBERS = ['"abc"', "nan", "inf", "-1e9", "1e308", "[]", "{}", "true", "9" * 400]
BAD_TOML_TEXTS = ["123", "-1e9", "nan", "[]", "{}", "true", '""', "'" + "x" * 5000 + "'"]
BAD_TOML_LISTS = ['"x"', "[]", "[1, 2, 3]", "[3000, 1000]", "[nan, 1]", "1e308", "[[1, 2]]"]


def corrupt_toml(valid: str, rng: random.Random) -> bytes:
    """A corrupted requirements TOML (the paper's file as ``valid``) as bytes: one value
    replaced by a wrong type or an impossible number, an unknown key, broken syntax, an
    empty document, bad bytes or a nesting bomb."""
    lines = valid.splitlines()
    assigns = [i for i, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith("#")
               and not ln.lstrip().startswith("[")]
    kind = rng.choice(["value", "value", "value", "unknown", "syntax", "empty", "bytes",
                       "bomb", "table"])
    if kind == "value":
        i = rng.choice(assigns)
        key, _, value = lines[i].partition("=")
        value = value.split("#")[0].strip()
        pool = (BAD_TOML_TEXTS if value.startswith('"') else BAD_TOML_LISTS
                if value.startswith("[") else BAD_TOML_NUMBERS)
        lines[i] = f"{key.rstrip()} = {rng.choice(pool)}"
    elif kind == "unknown":
        i = rng.choice(assigns)
        lines.insert(i + 1, rng.choice(["colour = 3", "thrust_kN = 1.0", "rpm_max = 3000"]))
    elif kind == "table":
        headers = [i for i, ln in enumerate(lines) if ln.startswith("[")]
        i = rng.choice(headers)
        lines[i] = rng.choice(["[aircraftt]", "[[variables]]", "[point]", "[constraints.x]"])
    text = "\n".join(lines) + "\n"
    if kind == "syntax":
        i = rng.choice(assigns)
        lines[i] = lines[i].replace("=", rng.choice(["", "==", ":"]), 1)
        text = "\n".join(lines) + "\n"
    elif kind == "empty":
        text = rng.choice(["", "\n", "# only a comment\n", "[aircraft]\n"])
    elif kind == "bomb":
        text = rng.choice(["a = " + "[" * 3000 + "]" * 3000, "a = " + "{b = " * 2000 + "1"
                           + "}" * 2000, "[point]\nthrust_N = 1" + "0" * 400]) + "\n"
    data = text.encode()
    if kind == "bytes":
        data = data[: len(data) // 2] + b"\xff\xfe\x80" + data[len(data) // 2:]
    return data


SECTIONS_VALID = ("# name = fuzz blade\n# blades = 4\n# hub_radius_m = 0.2\n"
                  "span_m,mass_per_length_kgpm,EI_flap_Nm2,EI_edge_Nm2,twist_deg\n"
                  "0.2,9.5,3.1e4,1.2e6,52\n0.4,7.0,2.0e4,8.0e5,40\n0.6,5.0,1.0e4,5.0e5,30\n"
                  "0.8,3.0,5.0e3,2.5e5,22\n0.95,2.0,2.0e3,1.0e5,15\n")
SECTIONS_BAD_HEADERS = ["# blades = 0", "# blades = 1000000000", "# blades = abc",
                        "# blades = 2.5", "# hub_radius_m = -1", "# hub_radius_m = 100",
                        "# hub_radius_m = nan", "# tip_mass_kg = -1", "# tip_mass_kg = 1e308",
                        "# tip_mass_kg = abc", "# precone_deg = 90", "# precone_deg = x"]


def corrupt_sections(valid: str, rng: random.Random) -> bytes:
    """A corrupted section-property CSV (structure/stations.py's format) as bytes."""
    lines = valid.splitlines()
    head = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    header, rows = body[0].split(","), [r.split(",") for r in body[1:]]
    kind = rng.choice(["number", "number", "nonpositive", "span", "drop", "header", "header",
                       "empty", "garbage", "bytes", "short", "ragged"])
    k = rng.randrange(len(rows))
    if kind == "number":
        rows[k][rng.randrange(len(header))] = rng.choice(MISSION_BAD_NUMBERS)
    elif kind == "nonpositive":
        rows[k][rng.randrange(1, 4)] = rng.choice(["0", "-1", "-1e5", "0.0"])
    elif kind == "span":
        rows[k][0] = rng.choice(["0.0" if k else "5", rows[k - 1][0] if k else "2"])
    elif kind == "drop":
        j = rng.randrange(len(header))
        header, rows = header[:j] + header[j + 1:], [r[:j] + r[j + 1:] for r in rows]
    elif kind == "header":
        head.append(rng.choice(SECTIONS_BAD_HEADERS))
    elif kind == "short":
        rows = rows[:1]
    elif kind == "ragged":
        rows[k].append(rng.choice(["1", "x,y"]))
    text = "\n".join([*head, ",".join(header), *(",".join(r) for r in rows)]) + "\n"
    if kind == "empty":
        text = rng.choice(["", "\n", ",".join(header) + "\n", "# blades = 4\n"])
    elif kind == "garbage":
        text = rng.choice(["\x00\x01\x02", "<html></html>", '{"json": true}',
                           "span_m;mass\n1;2\n"])
    data = text.encode()
    if kind == "bytes":
        data = data[:20] + b"\xff\xfe\x80\xe4" + data[20:]
    return data


def corrupt_nogo(valid: dict, rng: random.Random) -> bytes:
    """A corrupted nogo.json (structure/nogo.py's format) as bytes."""
    doc = copy.deepcopy(valid)
    kind = rng.choice(["band", "band", "band", "top", "syntax", "empty", "bytes", "bomb"])
    if kind == "band":
        band = doc["bands"][rng.randrange(len(doc["bands"]))]
        key = rng.choice(["rpm_min", "rpm_max", "engine_order", "mode", "crossing_rpm", "swap",
                          "delete"])
        if key == "swap":
            band["rpm_min"], band["rpm_max"] = band["rpm_max"] + 1, band["rpm_min"]
        elif key == "delete":
            del band[rng.choice(["rpm_min", "rpm_max", "mode", "engine_order"])]
        elif key == "engine_order":
            band[key] = rng.choice([0, -1, 1.5, True, "8", None, 1e308])
        elif key == "mode":
            band[key] = rng.choice([None, 1, [], {}, ""])
        else:
            band[key] = rng.choice(["abc", float("nan"), float("inf"), -5.0, None, [], True]
                                   if key != "crossing_rpm" else
                                   ["abc", float("nan"), float("inf"), [], True])
    elif kind == "top":
        choice = rng.choice(["version", "bands", "margin", "range"])
        if choice == "version":
            doc["format_version"] = rng.choice([2, 0, "1", None])
        elif choice == "bands":
            doc["bands"] = rng.choice([None, {}, "x", 3, [1, 2]])
        elif choice == "margin":
            doc["margin"] = rng.choice(["x", float("nan"), [], True])
        else:
            doc["operating_range_rpm"] = rng.choice([[1], "x", [1, 2, 3], 5])
    text = json.dumps(doc)
    if kind == "syntax":
        text = text[: rng.randrange(1, len(text) - 1)]
    elif kind == "empty":
        text = rng.choice(["", " ", "null", "[]", "42"])
    elif kind == "bomb":
        text = "[" * 100_000
    data = text.encode()
    if kind == "bytes":
        data = data[:10] + b"\xff\xfe\x80" + data[10:]
    return data


GIVEN_VALID = "step,rpm\n1,2000\n2,2100\n3,2200\n4,2300\n"


def corrupt_given(valid: str, rng: random.Random) -> bytes:
    """A corrupted given rpm schedule (``--baseline given=FILE``) for the 4-step mission
    of :data:`GIVEN_VALID` as bytes: wrong steps, bad rpm, missing columns, broken files.
    (An rpm outside the run's rpm range is refused by the solver's checks, not the reader:
    not generated here.)"""
    rows = [ln.split(",") for ln in valid.splitlines()[1:]]
    header = ["step", "rpm"]
    kind = rng.choice(["step", "step", "rpm", "rpm", "column", "rows", "empty", "garbage",
                       "bytes", "renamed"])
    k = rng.randrange(len(rows))
    if kind == "step":
        rows[k][0] = rng.choice(["7", "0", "-1", "2.5", "x", "", "nan",
                                 rows[(k + 1) % len(rows)][0]])
    elif kind == "rpm":
        rows[k][1] = rng.choice(["0", "-2000", "nan", "inf", "abc", "", "1,5"])
    elif kind == "column":
        j = rng.randrange(2)
        header, rows = header[:j] + header[j + 1:], [r[:j] + r[j + 1:] for r in rows]
    elif kind == "rows":
        rows = rows[:-1] if rng.random() < 0.5 else [*rows, ["5", "2400"]]
    elif kind == "renamed":
        header = ["step", "rpm", "pitch_deg"]
        rows = [[*r, "30"] for r in rows]
    text = "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"
    if kind == "empty":
        text = rng.choice(["", "\n", "step,rpm\n"])
    elif kind == "garbage":
        text = rng.choice(["\x00\x01", "<html></html>", "step;rpm\n1;2000\n"])
    data = text.encode()
    if kind == "bytes":
        data = data[:8] + b"\xff\xfe\x80" + data[8:]
    return data


def corrupt_polar_csv(valid: str, rng: random.Random) -> bytes:
    """A corrupted polar CSV (a propeller station's ``polar_csv``) as bytes."""
    lines = [ln for ln in valid.splitlines() if ln and not ln.startswith("#")]
    header, rows = lines[0].split(","), [ln.split(",") for ln in lines[1:]]
    kind = rng.choice(["number", "number", "cd", "drop", "short", "duplicate", "empty",
                       "garbage", "bytes", "mach"])
    k = rng.randrange(len(rows))
    if kind == "number":
        rows[k][rng.randrange(3)] = rng.choice(MISSION_BAD_NUMBERS)
    elif kind == "cd":
        rows[k][2] = rng.choice(["0", "-0.01", "-1"])
    elif kind == "drop":
        j = rng.randrange(3)
        header, rows = header[:j] + header[j + 1:], [r[:j] + r[j + 1:] for r in rows]
    elif kind == "short":
        rows = rows[:2]
    elif kind == "duplicate":
        rows = [list(r) for r in rows]
        for r in rows:
            r[0] = "0"
    elif kind == "mach":
        header = [*header, "mach"]
        rows = [[*r, str(0.1 + 0.1 * (i % 2))] if i else [*r, "2"] for i, r in enumerate(rows)]
    text = "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"
    if kind == "empty":
        text = rng.choice(["", "\n", "alpha_deg,cl,cd\n"])
    elif kind == "garbage":
        text = rng.choice(["\x00\x01\x02", "root:*:19000:0:99999:7:::\n", "alpha;cl;cd\n1;2;3\n"])
    data = text.encode()
    if kind == "bytes":
        data = data[:30] + b"\xff\xfe\x80" + data[30:]
    return data


#: arrays of a polar database the readers use (a defect elsewhere is no defect)
DATABASE_USED = ("alpha_deg", "cl", "cd", "polar_re", "polar_airfoil", "airfoil_names",
                 "airfoil_thickness", "airfoil_coords", "alpha_trusted_min",
                 "alpha_trusted_max", "cl_max", "alpha_max_ld", "re_values")


def small_database(path) -> dict:
    """The database at ``path`` cut to the paper propeller's four airfoils (arrays)."""
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        db = {k: z[k] for k in z.files}
    keep = np.flatnonzero(np.isin(db["airfoil_names"], ("fx74cl6140", "nplx", "naca653218",
                                                        "m5")))
    rows = np.flatnonzero(np.isin(db["polar_airfoil"], keep))
    index = {int(old): k for k, old in enumerate(keep)}
    for key in [k for k in db if k.startswith("airfoil_")]:
        db[key] = db[key][keep]
    for key in ("cl", "cd", "confidence", "polar_re", "alpha_trusted_min", "alpha_trusted_max",
                "alpha_max_ld", "cl_max", "ld_max"):
        db[key] = db[key][rows]
    db["polar_airfoil"] = np.array([index[int(a)] for a in db["polar_airfoil"][rows]],
                                   dtype=np.int32)
    return db


def corrupt_database(valid: dict, rng: random.Random) -> bytes:
    """A corrupted polar database (.npz bytes): an array of the readers with a NaN, a
    negative drag, the wrong shape or kind, missing; or a broken file."""
    import io as _io
    import pickle

    import numpy as np

    db = dict(valid)
    kind = rng.choice(["value", "value", "shape", "dtype", "missing", "file", "file"])
    key = rng.choice(DATABASE_USED)
    if kind == "value":
        key = rng.choice(["cl", "cd", "cd", "polar_re", "alpha_deg", "alpha_trusted_max",
                          "airfoil_thickness", "polar_airfoil"])
        arr = np.array(db[key], copy=True)
        flat = arr.reshape(-1)
        i = rng.randrange(flat.size)
        if key == "polar_airfoil":
            flat[i] = rng.choice([-1, 99])
        elif key == "alpha_deg":
            flat[i] = flat[i - 1] if i else flat[1]
        elif key == "alpha_trusted_max":
            flat[i] = -90.0
        elif key == "cl":  # any finite lift coefficient is physical
            flat[i] = rng.choice([np.nan, np.inf, -np.inf])
        elif key == "airfoil_thickness":
            flat[i] = rng.choice([np.nan, 0.0, -0.1, 1.5])
        else:  # drag and Reynolds numbers are positive
            flat[i] = rng.choice([np.nan, np.inf, -abs(float(flat[i])) - 1e-3, 0.0])
        db[key] = arr
    elif kind == "shape":
        arr = db[key]
        db[key] = arr[..., :-1] if arr.ndim > 1 and key in ("cl", "cd") else arr[:-1]
        if key in ("airfoil_names", "re_values"):
            db[key] = arr[:0]
    elif kind == "dtype":
        db[key] = db[key].astype(str) if db[key].dtype.kind != "U" else np.arange(db[key].size)
    elif kind == "missing":
        del db[rng.choice(DATABASE_USED[:-1])]
    buf = _io.BytesIO()
    np.savez(buf, **db)
    data = buf.getvalue()
    if kind == "file":
        data = rng.choice([b"", b"alpha,cl,cd\n0,0.1,0.01\n", data[: rng.randrange(1, 2000)],
                           pickle.dumps({"cl": [1.0]}), b"PK\x03\x04" + b"\x00" * 40,
                           data[: len(data) // 2]])
    return data


#: (variable, value) pairs every run must refuse with one line (a value in bad form); an
#: empty variable is unset for every PROPSCHED_* variable (config.from_environment,
#: commands.main.check_environment), so "" is no bad value
BAD_ENVIRONMENT = (
    [("PROPSCHED_THREADS", v) for v in ("abc", "0", "-1", "1.5", "1e3", "nan", " 2x",
                                        "1000000000")]
    + [("PROPSCHED_COMPRESSIBILITY", v) for v in ("maybe", "1", "yes", "of f", "onn")]
    + [("PROPSCHED_REYNOLDS", v) for v in ("re", "statio", "1e6")]
    + [("PROPSCHED_NCRIT", v) for v in ("nine", "0", "-1", "15", "nan", "inf")]
    + [("PROPSCHED_POLARS", v) for v in ("/no/such/polars.npz", "/", "/proc/self/status",
                                         "/dev/null")]
)


# ---------------------------------------------------------------- the harness


class Accepted(Exception):
    """Raised in place of the work a defective input should never reach."""


def fresh_process() -> None:
    """Forget what earlier cases left in this process (a CLI run starts empty): the cached
    polar databases and blended polar tables."""
    import propsched.geometry as geometry
    import propsched.polars as polars

    geometry._POLAR_TABLES.clear()
    polars._load_cached.cache_clear()


def run_case(argv, out, accept_at=(), env=None) -> str:
    """Run ``main(argv)`` once and classify it: ``clean`` (exit 2, one ``propsched: error``
    line, no traceback, nothing written at ``out``), ``partial`` (refused, but more than one
    line or something written), ``accepted`` (exit 0, or the run reached one of the
    functions ``accept_at`` = ``(module, name)`` pairs, standing for the work) or ``crash``
    (any other exit code, or a traceback)."""
    import contextlib
    import io as _io
    import os
    from unittest import mock

    from propsched.cli import main

    reached = []

    def work(*a, **k):
        reached.append(True)
        raise Accepted

    fresh_process()
    err = _io.StringIO()
    with contextlib.ExitStack() as stack:
        for module, name in accept_at:
            stack.enter_context(mock.patch.object(module, name, work))
        stack.enter_context(mock.patch.dict(os.environ, env or {}))
        stack.enter_context(contextlib.redirect_stderr(err))
        stack.enter_context(contextlib.redirect_stdout(_io.StringIO()))
        try:
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code
        except Accepted:
            code = 0
    text = err.getvalue()
    if reached or code == 0:
        return "accepted"
    lines = [ln for ln in text.strip().splitlines()
             if not re.search(r"\d%\|", ln)]  # progress bars
    if code != 2 or "Traceback" in text:
        return "crash"
    if len(lines) != 1 or not lines[0].startswith("propsched: error: ") or \
            os.path.lexists(out):
        return "partial"
    return "clean"


# ---------------------------------------------------------------- the surfaces

REPO = __import__("pathlib").Path(__file__).resolve().parents[1]
SMALL_MISSION = ("step,phase,altitude_m,velocity_mps,thrust_N\n1,takeoff,0,47.3,11137.3\n"
                 "2,climb,600,75,7000\n3,cruise,3048,114.15,3300\n4,descent,1000,90,2000\n")
QUIET = ["--nogo", "none", "--mode", "multi", "--plots", "none", "--no-diagnostics"]


def _work(*names):
    """(module, name) pairs of the work functions of the commands (``accept_at``)."""
    import importlib

    spots = {"schedule": ("propsched.commands.schedule", "schedule_mission"),
             "design": ("propsched.commands.design", "run_design"),
             "campbell": ("propsched.commands.campbell", "campbell")}
    return tuple((importlib.import_module(spots[n][0]), spots[n][1]) for n in names)


def surface_cases(surface: str, work, n: int, rng: random.Random):
    """``n`` cases (label, argv, output path, accept_at, environment) of ``surface``, their
    files written under the folder ``work``."""
    props = REPO / "tests" / "data" / "props"
    mission = work / "m.csv"
    mission.write_text(SMALL_MISSION)
    if surface == "propeller JSON":
        valid = json.loads((props / "apc_10x5.json").read_text())
        for st in valid["stations"]:
            st["polar_csv"] = str(props / st["polar_csv"])
        make = lambda: corrupt_propeller(valid, rng)  # noqa: E731
        argv = lambda p, o: ["analyze", str(p), "--rpm", "5400", "--velocity", "5",  # noqa: E731
                             "--out", str(o)]
        suffix, out_name, accept = ".json", "perf.csv", ()
    elif surface == "mission CSV":
        valid = (REPO / "missions" / "reference_103.csv").read_text()
        make = lambda: corrupt_mission(valid, rng)  # noqa: E731
        argv = lambda p, o: ["schedule", str(p), *QUIET, "--out", str(o)]  # noqa: E731
        suffix, out_name, accept = ".csv", "out", _work("schedule")
    elif surface == "requirements TOML":
        valid = (REPO / "src" / "propsched" / "data" / "requirements" / "paper.toml").read_text()
        make = lambda: corrupt_toml(valid, rng)  # noqa: E731
        argv = lambda p, o: ["design", "--requirements", str(p), "--plots", "none",  # noqa: E731
                             "--out", str(o)]
        suffix, out_name, accept = ".toml", "out", _work("design")
    elif surface == "sections CSV":
        make = lambda: corrupt_sections(SECTIONS_VALID, rng)  # noqa: E731
        argv = lambda p, o: ["campbell", "--sections", str(p), "--plots", "none",  # noqa: E731
                             "--out", str(o)]
        suffix, out_name, accept = ".csv", "out", _work("campbell")
    elif surface == "nogo.json":
        valid = json.loads((REPO / "missions" / "nogo_paper.json").read_text())
        make = lambda: corrupt_nogo(valid, rng)  # noqa: E731
        argv = lambda p, o: ["schedule", str(mission), "--nogo", str(p), "--mode",  # noqa: E731
                             "multi", "--plots", "none", "--no-diagnostics", "--out", str(o)]
        suffix, out_name, accept = ".json", "out", _work("schedule")
    elif surface == "given rpm file":
        make = lambda: corrupt_given(GIVEN_VALID, rng)  # noqa: E731
        argv = lambda p, o: ["schedule", str(mission), *QUIET[:2], "--plots", "none",  # noqa: E731
                             "--no-diagnostics", "--baseline", f"given={p}", "--out", str(o)]
        suffix, out_name, accept = ".csv", "out", _work("schedule")
    elif surface == "polar CSV":
        valid = (props / "naca4412_re5e4.csv").read_text()
        doc = json.loads((props / "apc_10x5.json").read_text())
        make = lambda: corrupt_polar_csv(valid, rng)  # noqa: E731
        suffix, out_name, accept = ".csv", "perf.csv", ()

        def argv(p, o):
            for st in doc["stations"]:
                st["polar_csv"] = p.name
            prop = p.with_suffix(".json")
            prop.write_text(json.dumps(doc))
            return ["analyze", str(prop), "--rpm", "5400", "--velocity", "5", "--out", str(o)]
    elif surface == "polar database":
        from propsched.polars import bundled_database_path

        valid = small_database(bundled_database_path())
        make = lambda: corrupt_database(valid, rng)  # noqa: E731
        argv = lambda p, o: ["--polars", str(p), "analyze", "--rpm", "2000",  # noqa: E731
                             "--velocity", "50", "--out", str(o)]
        suffix, out_name, accept = ".npz", "perf.csv", ()
    elif surface == "environment":
        for k in range(n):
            name, value = BAD_ENVIRONMENT[k % len(BAD_ENVIRONMENT)]
            out = work / f"env_{k}.csv"
            yield (f"{name}={value!r}", ["analyze", "--rpm", "2000", "--velocity", "50",
                                         "--out", str(out)], out, (), {name: value})
        return
    elif surface == "options":
        cases = list(bad_option_cases(str(mission)))
        for k in range(n):
            label, args = cases[k % len(cases)]
            out = work / f"opt_{k}"
            yield label, [*args, "--out", str(out)], out, (), None
        return
    else:
        raise ValueError(surface)
    for k in range(n):
        path = work / f"case_{k}{suffix}"
        data = make()
        path.write_bytes(data)
        out = work / f"{k}_{out_name}"
        yield f"case {k}: {data[:80]!r}", argv(path, out), out, accept, None


SURFACES = ("propeller JSON", "mission CSV", "requirements TOML", "sections CSV", "nogo.json",
            "given rpm file", "polar CSV", "polar database", "environment", "options")


def reliability(work, n: int, seed: int = 20261222, surfaces=SURFACES) -> dict:
    """surface -> {outcome: count, "failures": [labels]} over ``n`` cases of each surface
    (the environment and options surfaces run their listed cases once)."""
    from collections import Counter

    table = {}
    for s, surface in enumerate(surfaces):
        rng = random.Random(seed + s)
        folder = work / surface.replace(" ", "_").replace(".", "_")
        folder.mkdir(parents=True, exist_ok=True)
        size = {"environment": len(BAD_ENVIRONMENT),
                "options": len(list(bad_option_cases("m.csv")))}.get(surface, n)
        counts, failures = Counter(), []
        for label, argv, out, accept, env in surface_cases(surface, folder, size, rng):
            outcome = run_case(argv, out, accept, env)
            counts[outcome] += 1
            if outcome != "clean":
                failures.append(f"{outcome}: {label}")
        table[surface] = {**counts, "failures": failures}
    return table


def main(argv=None) -> int:
    """Print the reliability table (Markdown) of ``--cases N`` per surface."""
    import argparse
    import tempfile
    from pathlib import Path

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--cases", type=int, default=300)
    p.add_argument("--seed", type=int, default=20261222)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="propsched-fuzz-") as tmp:
        table = reliability(Path(tmp), args.cases, args.seed)
    print("| surface | cases | clean | partial | wrongly accepted | crash |")
    print("|---|---:|---:|---:|---:|---:|")
    for surface, row in table.items():
        total = sum(v for k, v in row.items() if k != "failures")
        print(f"| {surface} | {total} | {row.get('clean', 0)} | {row.get('partial', 0)} | "
              f"{row.get('accepted', 0)} | {row.get('crash', 0)} |")
    for surface, row in table.items():
        for f in row["failures"][:20]:
            print(f"{surface}: {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
