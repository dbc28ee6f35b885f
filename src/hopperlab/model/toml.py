"""Hoppers from TOML files, and back.

    name = "quadruped"          # optional label
    k = 10.0                    # required: stiffness k̃
    g = 0.4                     # required: gravity g̃
    beta2 = 1.2566370614359172  # required: touchdown angle (rad)
    beta1 = 0.0                 # optional, default 0
    kappa_h = 0.0               # optional lateral hip spring, default 0
    placement_gain = 0.0        # optional lateral foot placement gain, default 0
    stance_gravity = false      # optional, default false (the paper's figures)
    liftoff = "first"           # optional: "first" (eq. 5, default) or "each"
    alternate = false           # optional: each stance on the mirror image of the last feet
    design_delta2 = 0.737       # optional: the gait prescribed rest lengths were made for

    [parameters]                # optional: named design parameters (atlas axes, branches)
    w = 0.3                     # a number, or an expression of other parameters ("2 * w")

    [[legs]]                    # one table per leg, at least one
    foot = [0.3, 0.2, 0.0]      # required: foot offset from the virtual foot, z = 0
    stiffness = 0.25            # required: this leg's share of k
    # a foot component or a share may be an expression of the parameters: foot = ["-w", 0, 0]
    rest_length = "passive"     # optional, default "passive"; or a prescribed law:
    # rest_length = { duration = 0.63, chebyshev = [1.3, -0.01, ...] }

Unknown keys are errors, so a misspelt field never silently falls back to a default. The
expression grammar, and why it is this small, is in ``model/expressions.py``.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from . import expressions as expr
from .model import LIFTOFF_RULES, Leg, Model, Passive, Prescribed
from .units import with_physical

MAX_FILE_BYTES = 10_000_000
REQUIRED = ("k", "g", "beta2", "legs")
OPTIONAL = ("name", "beta1", "kappa_h", "placement_gain", "stance_gravity", "liftoff",
            "alternate", "design_delta2", "parameters", "physical", "sources")
# what a [physical] table gives in place of a field in model units
PHYSICAL_FOR = {"k": ("stiffness", "leg_stiffness"), "g": ("gravity",), "beta1": ("beta1",),
                "beta2": ("beta2",), "kappa_h": ("hip_stiffness",),
                "placement_gain": ("placement_gain",)}
SCALARS = ("k", "g", "beta2", "beta1", "kappa_h", "placement_gain", "design_delta2")
LEG_KEYS = ("foot", "stiffness", "rest_length")
LAW_KEYS = ("duration", "chebyshev")


class ModelFileError(ValueError):
    """A malformed model file: names the file, the field and what is allowed.

    A ``ValueError``: raised for a file that cannot be read, is not UTF-8 TOML, has an
    unknown or missing field, a value of the wrong type or out of range, or a parameter
    expression that does not evaluate.
    """


def load_model(path) -> Model:
    """The hopper a model file describes (its parameters at their declared values).

    The file gives the Model's fields in its units (``k`` = k̃, ``g`` = g̃, angles in rad,
    foot offsets in L0, prescribed rest lengths in L0 over a duration in L0/v0), one
    ``[[legs]]`` table per leg and optional named ``[parameters]``; unknown keys are errors.

    Parameters
    ----------
    path : str or os.PathLike
        The model file (TOML, UTF-8).

    Returns
    -------
    Model
        The hopper.

    Raises
    ------
    ModelFileError
        If the file cannot be read or is malformed; the message names the file, the field
        and what is allowed.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import hopperlab as hl
    >>> m = hl.preset("kangaroo", D=0.3)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "kangaroo.toml"
    >>> _ = path.write_text(hl.model_toml(m))
    >>> hl.load_model(path) == m
    True
    """
    return model_from_text(read_text(path), str(path))


def model_from_text(text: str, where: str = "model") -> Model:
    """The hopper a model file's text describes (``where`` names it in messages)."""
    return model_from_dict(parse(text, where), where)


def parse(text: str, where: str = "model") -> dict:
    """A model file's text as TOML data (not yet checked as a model)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelFileError(f"{where}: not valid TOML: {e}") from None
    except RecursionError:
        raise ModelFileError(f"{where}: nested too deeply to be a model file") from None


def read_text(path) -> str:
    """A model file's text (UTF-8, a regular file of at most MAX_FILE_BYTES)."""
    if not isinstance(path, (str, os.PathLike)):
        raise ModelFileError(f"path = {path!r} must be a file name")
    path = Path(path)
    try:
        if not path.is_file():  # a directory, a device (/dev/zero), a pipe that may never end
            raise ModelFileError(f"{path}: not a regular file" if path.exists() else
                                 f"{path}: no such model file")
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ModelFileError(f"{path}: {path.stat().st_size} bytes is too large for a model "
                                 f"file (at most {MAX_FILE_BYTES})")
        raw = path.read_bytes()
    except OSError as e:
        raise ModelFileError(f"{path}: cannot read the model file ({e.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark is allowed
    except UnicodeDecodeError as e:
        raise ModelFileError(f"{path}: not UTF-8 text (byte {e.start} is {raw[e.start]:#04x}); "
                             "TOML files are UTF-8") from None
    return text


def _number(where, key, value, params=None):
    """A number, or (where ``params`` are given) an expression of them."""
    if params is not None and isinstance(value, str):
        try:
            tree = expr.parse(value)
            unknown = sorted(expr.names(tree) - set(params))
            if unknown:
                raise expr.ExpressionError(
                    f"{value!r} uses {unknown[0]!r}, which is not a declared parameter "
                    f"(declared in [parameters]: {', '.join(sorted(params)) or 'none'})")
            return expr.evaluate(tree, params)
        except expr.ExpressionError as e:
            raise ModelFileError(f"{where}: {key}: {e}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelFileError(f"{where}: {key} = {value!r} must be a number"
                             + (" or an expression of the [parameters]" if params is not None
                                else ""))
    return float(value)


def _parameters(data: dict, where: str) -> dict[str, float]:
    """The declared parameters' values, checked: names, numbers or expressions, no cycles."""
    from .expressions import CONSTANTS, FUNCTIONS

    declared = data.get("parameters", {})
    if not isinstance(declared, dict):
        raise ModelFileError(f"{where}: parameters must be a table [parameters] of names = "
                             "numbers or expressions")
    for name, value in declared.items():
        import keyword

        if (not name.isidentifier() or keyword.iskeyword(name) or name in FUNCTIONS
                or name in CONSTANTS):
            raise ModelFileError(f"{where}: parameters: {name!r} cannot be a parameter's name "
                                 "(a name is letters, digits and _, not a Python keyword, a function or pi)")
        if name in REQUIRED + OPTIONAL:
            raise ModelFileError(f"{where}: parameters: {name!r} is a model field; set it as "
                                 f"{name} = ... (it is a parameter of every model already)")
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ModelFileError(f"{where}: parameters: {name} = {value!r} must be a number or "
                                 "an expression")
    try:
        return expr.resolve(declared)
    except expr.ExpressionError as e:
        raise ModelFileError(f"{where}: parameters: {e}") from None


def model_from_dict(data: dict, where: str = "model", params: dict | None = None) -> Model:
    """The model ``data`` describes; ``params``: values of its declared parameters (default:
    as declared)."""
    unknown = sorted(set(data) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise ModelFileError(f"{where}: unknown field(s) {', '.join(unknown)}; allowed are "
                             f"{', '.join(REQUIRED + OPTIONAL)}")
    physical = data.get("physical")
    if physical is not None:
        _check_physical(data, where)
    # with a [physical] table, k and g may come from it (its own checks name what it lacks)
    missing = [key for key in REQUIRED if key not in data
               and not (physical is not None and (key in ("k", "g") or any(
                   name in physical for name in PHYSICAL_FOR.get(key, ()))))]
    if missing:
        raise ModelFileError(f"{where}: missing required field(s) {', '.join(missing)}"
                             + (" (beta2 may also be physical.beta2)" if physical is not None
                                and "beta2" in missing else ""))
    legs_data = data["legs"]
    if not isinstance(legs_data, list) or not legs_data or not all(isinstance(v, dict) for v in legs_data):
        raise ModelFileError(f"{where}: legs must be one or more [[legs]] tables")
    if params is None:
        params = _parameters(data, where)
    given = physical or {}
    legs = tuple(_leg(leg, f"{where}: legs[{i}]", params, "feet" in given,
                      "leg_stiffness" in given) for i, leg in enumerate(legs_data))
    fields = {key: _number(where, key, data[key]) for key in SCALARS if key in data}
    for flag in ("stance_gravity", "alternate"):
        if flag in data:
            if not isinstance(data[flag], bool):
                raise ModelFileError(f"{where}: {flag} = {data[flag]!r} must be true or false")
            fields[flag] = data[flag]
    if "liftoff" in data:
        if data["liftoff"] not in LIFTOFF_RULES:
            raise ModelFileError(f"{where}: liftoff = {data['liftoff']!r} must be one of "
                                 f"{', '.join(LIFTOFF_RULES)}")
        fields["liftoff"] = data["liftoff"]
    if "name" in data:
        if not isinstance(data["name"], str):
            raise ModelFileError(f"{where}: name = {data['name']!r} must be a string")
        fields["name"] = data["name"]
    else:
        fields["name"] = Path(where).stem if where.lower().endswith(".toml") else "custom"
    have = tuple(fields)
    if physical is not None:
        fields.setdefault("stance_gravity", True)  # a real hopper: gravity acts in stance too
        fields.setdefault("k", 1.0)  # placeholders the physical values replace
        fields.setdefault("beta2", 1.0)
    try:
        model = Model(legs=legs, **fields)
        return model if physical is None else with_physical(model, physical, "physical", have)
    except ValueError as e:
        raise ModelFileError(f"{where}: {e}") from None


def _check_physical(data: dict, where: str) -> None:
    """A [physical] table's shape, and no quantity given twice (also in model units), and a
    [sources] table of strings or {source, range} tables."""
    physical = data["physical"]
    if not isinstance(physical, dict):
        raise ModelFileError(f"{where}: physical must be a table [physical] of quantities such "
                             "as mass = \"7 kg\"")
    for key, names in PHYSICAL_FOR.items():
        both = [name for name in names if name in physical]
        if key in data and both:
            raise ModelFileError(f"{where}: {key} and physical.{both[0]} give one quantity "
                                 "twice: keep one")
    sources = data.get("sources", {})
    if not isinstance(sources, dict) or not all(
            isinstance(v, str) or (isinstance(v, dict) and set(v) <= {"source", "range", "note"}
                                   and all(isinstance(x, str) for x in v.values()))
            for v in sources.values()):
        raise ModelFileError(f"{where}: sources must be a table of name = \"source\" or "
                             "name = { source = \"...\", range = \"...\" }")


def _leg(data: dict, where: str, params: dict, physical_foot: bool = False,
         physical_stiffness: bool = False) -> Leg:
    unknown = sorted(set(data) - set(LEG_KEYS))
    if unknown:
        raise ModelFileError(f"{where}: unknown field(s) {', '.join(unknown)}; allowed are "
                             f"{', '.join(LEG_KEYS)}")
    for key, physical, name in (("foot", physical_foot, "feet"),
                                ("stiffness", physical_stiffness, "leg_stiffness")):
        if key not in data and not physical:
            raise ModelFileError(f"{where}: missing required field {key}")
        if key in data and physical:
            raise ModelFileError(f"{where}: {key} and physical.{name} give the leg's {key} "
                                 "twice: keep one")
    foot = data.get("foot", [0.0, 0.0, 0.0])
    if not isinstance(foot, list) or len(foot) != 3:
        raise ModelFileError(f"{where}: foot = {foot!r} must be a list of 3 numbers [x, y, z]")
    foot = tuple(_number(where, f"foot[{i}]", c, params) for i, c in enumerate(foot))
    stiffness = _number(where, "stiffness", data.get("stiffness", 1.0), params)
    law = data.get("rest_length", "passive")
    if law == "passive":
        rest: Passive | Prescribed = Passive()
    elif isinstance(law, dict):
        unknown = sorted(set(law) - set(LAW_KEYS))
        if unknown or any(key not in law for key in LAW_KEYS):
            raise ModelFileError(f"{where}: rest_length must be \"passive\" or a table with "
                                 f"exactly {' and '.join(LAW_KEYS)}, got {sorted(law)}")
        coeffs = law["chebyshev"]
        if not isinstance(coeffs, list) or not coeffs:
            raise ModelFileError(f"{where}: rest_length.chebyshev must be a non-empty list of numbers")
        coeffs = [_number(where, f"rest_length.chebyshev[{i}]", c) for i, c in enumerate(coeffs)]
        try:
            rest = Prescribed(tuple(coeffs), _number(where, "rest_length.duration", law["duration"]))
        except ValueError as e:
            raise ModelFileError(f"{where}: rest_length: {e}") from None
    else:
        raise ModelFileError(f"{where}: rest_length = {law!r} must be \"passive\" or a table "
                             "{ duration = ..., chebyshev = [...] }")
    try:
        return Leg(foot, stiffness, rest)
    except ValueError as e:
        raise ModelFileError(f"{where}: {e}") from None


def model_toml(model: Model) -> str:
    """The model as a TOML file that ``load_model`` reads back to an equal model (written
    by tomli-w, so every name, quotes and newlines included, round-trips).

    Parameters
    ----------
    model : Model
        The hopper.

    Returns
    -------
    str
        The file's text: every scalar field, then one ``[[legs]]`` table per leg (foot,
        stiffness share, rest-length law).

    Raises
    ------
    ValueError
        If ``model`` is not a Model.

    Examples
    --------
    >>> import hopperlab as hl
    >>> print(hl.model_toml(hl.preset("slip3d")).splitlines()[:3])
    ['name = "slip3d"', 'k = 10.0', 'g = 0.4']
    """
    import tomli_w

    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} must be a hopperlab Model")
    data = {"name": model.name, "k": model.k, "g": model.g, "beta1": model.beta1,
            "beta2": model.beta2, "kappa_h": model.kappa_h,
            "placement_gain": model.placement_gain, "stance_gravity": model.stance_gravity,
            "liftoff": model.liftoff, "alternate": model.alternate}
    if model.design_delta2 is not None:
        data["design_delta2"] = model.design_delta2
    legs = []
    for leg in model.legs:
        law = leg.rest_length
        rest = "passive" if isinstance(law, Passive) else {
            "duration": law.duration, "chebyshev": [float(c) for c in law.coefficients]}
        legs.append({"foot": [float(c) for c in leg.foot], "stiffness": leg.stiffness,
                     "rest_length": rest})
    data["legs"] = legs
    if model.scale is not None:  # the units; the model's fields stay in model units (exact)
        data["physical"] = {"mass": f"{model.scale.mass!r} kg",
                            "leg_length": f"{model.scale.length!r} m",
                            "touchdown_speed": f"{model.scale.speed!r} m/s"}
    return tomli_w.dumps(data)
