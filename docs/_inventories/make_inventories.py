"""Write the small intersphinx inventories of ``docs/_inventories`` from the table below.

The docs build has no network, so Sphinx cannot fetch the ``objects.inv`` of numpy,
scipy, Python, Gymnasium, stable-baselines3, python-control and matplotlib.  Instead each
``<name>.inv`` here lists only the objects our docstrings and pages refer to (the types
of the numpydoc sections, the functions the text names), with the page of the project's
real documentation where each is described; ``docs/conf.py`` reads them from disk and
links to the real base URL.  To link a new name, add a row and run::

    python docs/_inventories/make_inventories.py

The files are Sphinx inventory version 2 (a four-line header, then one
``name domain:role priority uri dispname`` line per object, zlib-compressed), the format
``sphinx.util.inventory`` reads.  In a URI of the table ``$`` stands for the object's name
(expanded here: Sphinx itself expands only a trailing one) and a display name ``-`` for
the name itself, as in the projects' own inventories.
"""

from __future__ import annotations

import sys
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: Project key (as in ``intersphinx_mapping``) -> (project title, version, rows).  A row
#: is ``(name, "domain:role", uri relative to the project's base URL, display name)``.
INVENTORIES: dict[str, tuple[str, str, list[tuple[str, str, str, str]]]] = {
    "python": ("Python", "3.11", [
        ("float", "py:class", "library/functions.html#$", "-"),
        ("int", "py:class", "library/functions.html#$", "-"),
        ("bool", "py:class", "library/functions.html#$", "-"),
        ("object", "py:class", "library/functions.html#$", "-"),
        ("str", "py:class", "library/stdtypes.html#$", "-"),
        ("bytes", "py:class", "library/stdtypes.html#$", "-"),
        ("dict", "py:class", "library/stdtypes.html#$", "-"),
        ("list", "py:class", "library/stdtypes.html#$", "-"),
        ("tuple", "py:class", "library/stdtypes.html#$", "-"),
        ("set", "py:class", "library/stdtypes.html#$", "-"),
        ("None", "py:data", "library/constants.html#$", "-"),
        ("open", "py:function", "library/functions.html#$", "-"),
        ("bltin-boolean-values", "std:label", "library/stdtypes.html#$", "Boolean Values"),
        ("sequence", "std:term", "glossary.html#term-sequence", "-"),
        ("mapping", "std:term", "glossary.html#term-mapping", "-"),
        ("callable", "std:term", "glossary.html#term-callable", "-"),
        ("iterable", "std:term", "glossary.html#term-iterable", "-"),
        ("path-like object", "std:term", "glossary.html#term-path-like-object", "-"),
        ("file-like object", "std:term", "glossary.html#term-file-like-object", "-"),
        ("collections.abc.Sequence", "py:class", "library/collections.abc.html#$", "-"),
        ("collections.abc.Mapping", "py:class", "library/collections.abc.html#$", "-"),
        ("collections.abc.Callable", "py:class", "library/collections.abc.html#$", "-"),
        ("collections.abc.Iterable", "py:class", "library/collections.abc.html#$", "-"),
        ("collections.abc.Iterator", "py:class", "library/collections.abc.html#$", "-"),
        ("pathlib.Path", "py:class", "library/pathlib.html#$", "-"),
        ("os.PathLike", "py:class", "library/os.html#$", "-"),
        ("abc.ABC", "py:class", "library/abc.html#$", "-"),
        ("argparse", "py:module", "library/argparse.html#module-$", "-"),
        ("argparse.ArgumentParser", "py:class", "library/argparse.html#$", "-"),
        ("argparse.Namespace", "py:class", "library/argparse.html#$", "-"),
        ("functools.partial", "py:function", "library/functools.html#$", "-"),
        ("csv.DictWriter", "py:class", "library/csv.html#$", "-"),
        ("json.dumps", "py:function", "library/json.html#$", "-"),
        ("dataclasses", "py:module", "library/dataclasses.html#module-$", "-"),
        ("dataclasses.dataclass", "py:function", "library/dataclasses.html#$", "-"),
        ("multiprocessing", "py:module", "library/multiprocessing.html#module-$", "-"),
        ("BaseException", "py:exception", "library/exceptions.html#$", "-"),
        ("Exception", "py:exception", "library/exceptions.html#$", "-"),
        ("ValueError", "py:exception", "library/exceptions.html#$", "-"),
        ("TypeError", "py:exception", "library/exceptions.html#$", "-"),
        ("RuntimeError", "py:exception", "library/exceptions.html#$", "-"),
        ("KeyError", "py:exception", "library/exceptions.html#$", "-"),
        ("ImportError", "py:exception", "library/exceptions.html#$", "-"),
        ("OSError", "py:exception", "library/exceptions.html#$", "-"),
        ("FileExistsError", "py:exception", "library/exceptions.html#$", "-"),
        ("FileNotFoundError", "py:exception", "library/exceptions.html#$", "-"),
        ("KeyboardInterrupt", "py:exception", "library/exceptions.html#$", "-"),
        ("SystemExit", "py:exception", "library/exceptions.html#$", "-"),
        ("UserWarning", "py:exception", "library/exceptions.html#$", "-"),
    ]),
    "numpy": ("NumPy", "2.4", [
        ("numpy.ndarray", "py:class", "reference/generated/$.html#$", "-"),
        ("numpy.dtype", "py:class", "reference/generated/$.html#$", "-"),
        ("numpy.float64", "py:class", "reference/arrays.scalars.html#$", "-"),
        ("numpy.float32", "py:class", "reference/arrays.scalars.html#$", "-"),
        ("numpy.int64", "py:class", "reference/arrays.scalars.html#$", "-"),
        ("numpy.bool", "py:class", "reference/arrays.scalars.html#$", "-"),
        ("numpy.random.Generator", "py:class", "reference/random/generator.html#$", "-"),
        ("numpy.random.default_rng", "py:function", "reference/random/generator.html#$", "-"),
        ("numpy.interp", "py:function", "reference/generated/$.html#$", "-"),
        ("array_like", "std:term", "glossary.html#term-array_like", "-"),
    ]),
    "scipy": ("SciPy", "1.17", [
        ("scipy.integrate.solve_ivp", "py:function", "reference/generated/$.html#$", "-"),
        ("scipy.integrate.Radau", "py:class", "reference/generated/$.html#$", "-"),
        ("scipy.optimize", "py:module", "reference/optimize.html#module-$", "-"),
        ("scipy.optimize.minimize", "py:function", "reference/generated/$.html#$", "-"),
        ("scipy.optimize.minimize_scalar", "py:function", "reference/generated/$.html#$",
         "-"),
        ("scipy.optimize.brentq", "py:function", "reference/generated/$.html#$", "-"),
        ("scipy.signal.welch", "py:function", "reference/generated/$.html#$", "-"),
        ("scipy.signal.sosfilt", "py:function", "reference/generated/$.html#$", "-"),
        ("scipy.stats.bootstrap", "py:function", "reference/generated/$.html#$", "-"),
    ]),
    "matplotlib": ("Matplotlib", "3.11", [
        ("matplotlib.figure.Figure", "py:class", "api/_as_gen/$.html#$", "-"),
        ("matplotlib.axes.Axes", "py:class", "api/_as_gen/$.html#$", "-"),
        ("matplotlib.pyplot.subplots", "py:function", "api/_as_gen/$.html#$", "-"),
    ]),
    "gymnasium": ("Gymnasium", "1.4", [
        ("gymnasium.Env", "py:class", "api/env/#$", "-"),
        # the name autodoc gives the class in signatures: the same page
        ("gymnasium.core.Env", "py:class", "api/env/#gymnasium.Env", "-"),
        ("gymnasium.Env.step", "py:method", "api/env/#$", "-"),
        ("gymnasium.Env.reset", "py:method", "api/env/#$", "-"),
        ("gymnasium.Wrapper", "py:class", "api/wrappers/#$", "-"),
        ("gymnasium.core.Wrapper", "py:class", "api/wrappers/#gymnasium.Wrapper", "-"),
        ("gymnasium.make", "py:function", "api/registry/#$", "-"),
        ("gymnasium.make_vec", "py:function", "api/registry/#$", "-"),
        ("gymnasium.spaces.Box", "py:class", "api/spaces/fundamental/#$", "-"),
        ("gymnasium.vector.VectorEnv", "py:class", "api/vector/#$", "-"),
        ("gymnasium.vector.vector_env.VectorEnv", "py:class",
         "api/vector/#gymnasium.vector.VectorEnv", "-"),
        ("gymnasium.vector.SyncVectorEnv", "py:class", "api/vector/sync_vector_env/#$", "-"),
        ("gymnasium.utils.env_checker.check_env", "py:function", "api/utils/#$", "-"),
    ]),
    "sb3": ("Stable Baselines3", "2.9", [
        ("stable_baselines3", "py:module", "index.html#module-$", "-"),
        ("stable_baselines3.PPO", "py:class", "modules/ppo.html#stable_baselines3.ppo.PPO",
         "-"),
        ("stable_baselines3.ppo.PPO", "py:class", "modules/ppo.html#$", "-"),
        ("stable_baselines3.SAC", "py:class", "modules/sac.html#stable_baselines3.sac.SAC",
         "-"),
        ("stable_baselines3.sac.SAC", "py:class", "modules/sac.html#$", "-"),
        ("stable_baselines3.TD3", "py:class", "modules/td3.html#stable_baselines3.td3.TD3",
         "-"),
        ("stable_baselines3.td3.TD3", "py:class", "modules/td3.html#$", "-"),
        ("stable_baselines3.common.base_class.BaseAlgorithm", "py:class",
         "modules/base.html#$", "-"),
        ("stable_baselines3.common.vec_env.VecEnv", "py:class", "guide/vec_envs.html#$", "-"),
        ("stable_baselines3.common.vec_env.base_vec_env.VecEnv", "py:class",
         "guide/vec_envs.html#stable_baselines3.common.vec_env.VecEnv", "-"),
        ("stable_baselines3.common.vec_env.DummyVecEnv", "py:class", "guide/vec_envs.html#$",
         "-"),
        ("stable_baselines3.common.vec_env.VecNormalize", "py:class",
         "guide/vec_envs.html#$", "-"),
        ("stable_baselines3.common.vec_env.VecMonitor", "py:class", "guide/vec_envs.html#$",
         "-"),
        ("stable_baselines3.common.env_checker.check_env", "py:function",
         "common/env_checker.html#$", "-"),
    ]),
    "control": ("Python Control Systems Library", "0.10", [
        ("control.lqr", "py:function", "generated/$.html#$", "-"),
        ("control.dlqr", "py:function", "generated/$.html#$", "-"),
        ("control.dlqe", "py:function", "generated/$.html#$", "-"),
        ("control.ss", "py:function", "generated/$.html#$", "-"),
        ("control.tf", "py:function", "generated/$.html#$", "-"),
        ("control.StateSpace", "py:class", "generated/$.html#$", "-"),
        ("control.TransferFunction", "py:class", "generated/$.html#$", "-"),
        ("control.forced_response", "py:function", "generated/$.html#$", "-"),
        ("control.frequency_response", "py:function", "generated/$.html#$", "-"),
    ]),
}


def inventory_bytes(project: str, version: str, rows: list[tuple[str, str, str, str]]
                    ) -> bytes:
    """One inventory file (version 2) of ``rows``.

    Parameters
    ----------
    project, version : str
        The header's project name and version.
    rows : list of tuple of str
        ``(name, "domain:role", uri, dispname)``.

    Returns
    -------
    bytes
        The header followed by the zlib-compressed object lines.

    Raises
    ------
    ValueError
        A row with an empty field, a role without its domain, or a name twice.
    """
    seen: set[tuple[str, str]] = set()
    lines = []
    for name, role, uri, disp in rows:
        if not (name and uri and disp) or ":" not in role:
            raise ValueError(f"{project}: malformed row {(name, role, uri, disp)!r}")
        if (name, role) in seen:
            raise ValueError(f"{project}: {name} ({role}) is listed twice")
        seen.add((name, role))
        lines.append(f"{name} {role} -1 {uri.replace('$', name)} {disp}\n")
    head = ("# Sphinx inventory version 2\n"
            f"# Project: {project}\n"
            f"# Version: {version}\n"
            "# The remainder of this file is compressed using zlib.\n")
    return head.encode() + zlib.compress("".join(lines).encode(), 9)


def main(out: Path = HERE) -> list[Path]:
    """Write every ``<name>.inv`` of :data:`INVENTORIES` into ``out``; return the paths."""
    paths = []
    for key, (project, version, rows) in INVENTORIES.items():
        path = out / f"{key}.inv"
        path.write_bytes(inventory_bytes(project, version, rows))
        paths.append(path)
    return paths


if __name__ == "__main__":
    for p in main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE):
        print(p)
