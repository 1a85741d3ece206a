"""``ebvs-cert estimator``: the symbolic Theorem 1 estimator of a profile f(u) and its bounds."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from ..exceptions import ConfigError, KernelError
from ..model.estimator import MotionEnvelope, derive_estimator, estimator_bounds
from ..setup import Kernel, Pattern
from .common import print_json, print_table, warn
from .setup_args import load_cli_setup

__all__ = ["cmd_estimator", "parse_params", "kernel_from_values"]


def parse_params(items: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` items of ``--param`` as a dict.

    Parameters
    ----------
    items : sequence of str
        E.g. ``["sigma=300"]``.

    Returns
    -------
    dict
        Name -> value.

    Raises
    ------
    ConfigError
        If an item has no ``=`` or its value is not a number.

    Examples
    --------
    >>> parse_params(["sigma=300", "k = 2e-3"])
    {'sigma': 300.0, 'k': 0.002}
    """
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--param takes NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError as exc:
            raise ConfigError(f"--param {name.strip()}: {value.strip()!r} is not a number") from exc
    return out


def kernel_from_values(values: Sequence[float]) -> Kernel:
    """The kernel of ``--kernel NU NV [OFFSET_U [OFFSET_V]]``.

    Parameters
    ----------
    values : sequence of float
        Two to four numbers: the kernel's width and height [px] (whole numbers), then the
        offsets of its centre from the principal point [px].

    Returns
    -------
    Kernel
        The kernel.

    Raises
    ------
    KernelError
        If there are not 2 to 4 values or NU, NV are not positive whole numbers.
    """
    if not 2 <= len(values) <= 4:
        raise KernelError(f"--kernel takes NU NV [OFFSET_U [OFFSET_V]] (2 to 4 numbers), got {len(values)}")
    nu, nv, *off = values
    for name, v in (("NU", nu), ("NV", nv)):
        if v != int(v) or v < 1:
            raise KernelError(f"--kernel {name} must be a positive whole number of pixels, got {v:g}")
    return Kernel(nu=int(nu), nv=int(nv), offset_u=float(off[0]) if off else 0.0,
                  offset_v=float(off[1]) if len(off) > 1 else 0.0)


def cmd_estimator(args: argparse.Namespace) -> int:
    """Derive Theorem 1's estimator M for ``--profile`` and, with values for its parameters, the bounds.

    Parameters
    ----------
    args : argparse.Namespace
        ``profile``, ``param``, ``kernel``, ``u_range``, ``config`` and ``json``.

    Returns
    -------
    int
        0.
    """
    setup = load_cli_setup(args)
    given = parse_params(args.param)
    kernel = kernel_from_values(args.kernel) if args.kernel else setup.kernel_q
    defaults = {**setup.pattern_q.param_dict, **setup.pattern_l.param_dict}
    # the pattern parses the profile; keep the parameters it uses
    probe = Pattern(args.profile, {**defaults, **given}, u_range=tuple(args.u_range))
    used = set(probe.symbols())
    for name in sorted(set(given) - used):
        warn(f"--param {name}: the profile {args.profile!r} has no parameter {name!r} (ignored)")
    params = {n: v for n, v in probe.param_dict.items() if n in used}
    pattern = Pattern(probe.expr, params, u_range=probe.u_range)
    deriv = derive_estimator(pattern)
    out: dict[str, Any] = deriv.to_dict()
    out["params"] = params
    if all(v is not None for v in params.values()):
        env = MotionEnvelope.from_orbit(setup.orbit.a, setup.orbit.omega)
        b = estimator_bounds(pattern, kernel, setup.camera, env, setup.control.dt)
        out["bounds"] = b.to_dict()
        out["envelope"] = vars(env)
        out["kernel"] = {"nu": kernel.nu, "nv": kernel.nv, "offset_u": kernel.offset_u,
                         "offset_v": kernel.offset_v}
    else:
        missing = sorted(n for n, v in params.items() if v is None)
        out["bounds"] = None
        out["note"] = f"numeric bounds need values: give --param {missing[0]}=VALUE"
    if args.json:
        print_json(out)
    else:
        print(f"profile f(u) = {deriv.profile}")
        print(f"M        = {deriv.M}")
        print(f"         = ({deriv.constant}) * {deriv.isolates}")
        print(f"isolates : {deriv.isolates}")
        print(f"asymmetric kernel adds: {deriv.asymmetric_term}   (S_u = sum of w*u)")
        print(f"L_time   = {deriv.L_time}")
        print(f"L_space  = {deriv.L_space}")
        if deriv.eps_paper is not None:
            print(f"eps (paper form) = {deriv.eps_paper}")
        if out["bounds"] is not None:
            print_table("numeric bounds (setup envelope):", out["bounds"])
        else:
            print(out["note"])
    return 0
