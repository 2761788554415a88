"""The C of a step emitted from its parts (:mod:`oc_mod.sim.step_parts`): the right-hand
side as one function called per Runge-Kutta stage, and the stage sums, ``Theta' Phi``, the
weights' norm and their outer products as loops over arrays, which gcc and clang vectorise
(the straight-line code of the whole step they do not). :func:`oc_mod.sim.backends.emit
.batch_source` wraps it in the driver. This is the one-run library (``vd`` a plain double);
lock-step libraries are emitted as straight-line code from the same operations in the same
order (:mod:`oc_mod.sim.step_mirror`), so each lane computes what the single run computes."""

from __future__ import annotations

from oc_mod.sim.backends.c_ops import c_function
from oc_mod.sim.step_parts import StepParts, row_ranges

__all__ = ["INLINE_LIMIT", "parts_step"]

#: Largest step (SX instructions, each part times its calls) whose parts are inlined.
INLINE_LIMIT = 2000

_STEP = ("static inline void step(const vu* restrict s, const double* restrict R, "
         "const vd* restrict D,\n                        vu* restrict sn, vd* restrict out, "
         "vd* restrict uk) {\n")

# Theta is vec(Theta) ([column j][row i]). Phi' Theta and the sum of squares in four
# partial sums (a chain of m dependent additions would set the step's time; the partial
# sums are contiguous, so the compilers pack them in one vector); the outer products
# column by column, the inner loop over the rows contiguous.
_WEIGHT_LOOPS = """\
typedef double v4 __attribute__((vector_size(32)));
typedef double v4u __attribute__((vector_size(32), aligned(8)));
#define L4(p) (*(const v4u*)(p))
static inline vd uad(const vu* restrict T, const vd* restrict Phi, vd* restrict v, int sq) {{
  v4 q = {{0.0, 0.0, 0.0, 0.0}}, a, x;
  int i, j;
  for (j = 0; j < {p}; ++j) {{
    const double* t = T + {m} * j;
    a = L4(t) * L4(Phi);
    if (sq) {{
      x = L4(t);
      q = j ? q + x * x : x * x;
    }}
    for (i = 4; i + 4 <= {m}; i += 4) {{
      a = a + L4(t + i) * L4(Phi + i);
      if (sq) {{
        x = L4(t + i);
        q = q + x * x;
      }}
    }}
    for (; i < {m}; ++i) {{
      a[0] = a[0] + t[i] * Phi[i];
      if (sq) q[0] = q[0] + t[i] * t[i];
    }}
    v[j] = (a[0] + a[1]) + (a[2] + a[3]);
  }}
  return (q[0] + q[1]) + (q[2] + q[3]);
}}
"""
# fewer than four basis functions: one chain per column, and one for the squares
_WEIGHT_CHAINS = """\
static inline vd uad(const vu* restrict T, const vd* restrict Phi, vd* restrict v, int sq) {{
  vd q = 0.0, acc;
  int i, j;
  for (j = 0; j < {p}; ++j) {{
    const double* t = T + {m} * j;
    acc = t[0] * Phi[0];
    for (i = 1; i < {m}; ++i) acc = acc + t[i] * Phi[i];
    v[j] = acc;
    if (sq)
      for (i = 0; i < {m}; ++i) q = (j || i) ? q + t[i] * t[i] : t[i] * t[i];
  }}
  return q;
}}
"""
_WEIGHT_UPDATES = """\
/* the flow: kT = d T + g c' (d = 0 without damping) */
static inline void flow(vd* restrict kT, const vd* restrict g, const vd* restrict c, vd d,
                        const vu* restrict T) {{
  int i, j;
  for (j = 0; j < {p}; ++j)
    for (i = 0; i < {m}; ++i) kT[i + {m} * j] = {flow_expr};
}}
/* the exact step: Tn = alpha T - g w' */
static inline void wstep(vu* restrict Tn, const vu* restrict T, vd alpha, const vd* restrict g,
                         const vd* restrict w) {{
  int i, j;
  for (j = 0; j < {p}; ++j)
    for (i = 0; i < {m}; ++i) Tn[i + {m} * j] = {step_expr};
}}

"""


def _combine(dest: str, parts: StepParts, weights: list[tuple[int, str]]) -> str:
    """``dest[e] = y0[e] + (w_0 k_0[e] + w_1 k_1[e] + ...)`` over the moving rows, summed
    in the composed Function's order (``sum`` from zero)."""
    if not weights:
        return ""
    out = []
    for a, b in parts.moving:
        terms = f"{weights[0][1]} * k[{weights[0][0]}][e]"
        for j, w in weights[1:]:
            terms = f"({terms}) + {w} * k[{j}][e]"
        out.append(f"  for (e = {a}; e < {b}; ++e) {dest}[e] = y0[e] + ({terms});\n")
    return "".join(out)


def _still(parts: StepParts, ny: int, skip: range = range(0)) -> list[tuple[int, int]]:
    """The rows of ``y`` no slope moves (outside ``skip``), as ranges."""
    moving = {e for a, b in parts.moving for e in range(a, b)}
    return list(row_ranges([e for e in range(ny) if e not in moving and e not in skip]))


def _copy(dest: str, src: str, ranges: list[tuple[int, int]]) -> str:
    return "".join(f"  for (e = {a}; e < {b}; ++e) {dest}[e] = {src}[e];\n" for a, b in ranges)


def _stage_sums(parts: StepParts, ny: int, nr: int, nu: int, call: str, final: str,
                still: list[tuple[int, int]]) -> list[str]:
    """Stages 2.. (their sums into ``yi`` and ``call`` formatted with the stage, its column
    and its delay weights' places) and the final sum into ``final``; the ``still`` rows
    (no slope moves them) copied from ``y0`` into ``yi`` once and into ``final``."""
    ns = len(set(parts.columns))
    body = [_copy("yi", "y0", still)]
    for i in range(1, len(parts.columns)):
        ws = [(j, f"(splat({a!r}) * dt)") for j, a in enumerate(parts.A[i]) if a != 0.0]
        col = parts.columns[i]
        body.append(_combine("yi", parts, ws))
        body.append(call.format(i=i, r=f"R + {col * nr}", d=f"D + {col * nu}",
                                a=f"s[{ny + 3 + col}]", b=f"s[{ny + 3 + ns + col}]"))
    ws = [(j, f"(splat({bj!r}) * dt)") for j, bj in enumerate(parts.b) if bj != 0.0]
    body.append(_combine(final, parts, ws))
    if final != "yi":
        body.append(_copy(final, "y0", still))
    return body


def parts_step(parts: StepParts, ny: int, nr: int, nu: int, helpers: dict[str, int]) -> str:
    """The C of ``step(s, R, D, sn, out, uk)`` from ``parts``, with the functions it calls.

    Parameters
    ----------
    parts : StepParts
        The step's parts.
    ny, nr, nu : int
        Sizes of the loop's state, of one stage's command and of the plant input.
    helpers : dict of str to int
        The libm helpers used are added here.

    Returns
    -------
    str
    """
    # a small step's parts inlined where they are called: the calls then cost more than the
    # code they share (a four-state loop ran 4-9 % slower as calls, 0-6 % faster inlined);
    # a large one's kept as functions (the GTM's coupled step, inlined, 9 % slower)
    # the first stage is in `first`, except in the weighted exact step's (after its T0)
    own_first = parts.basis is not None and parts.tail is not None
    calls = {parts.first: 1, parts.stage: len(parts.columns) - (not own_first)}
    if parts.tail is not None:
        calls[parts.tail] = 1
    if parts.basis is not None:
        calls[parts.basis] = len(parts.columns) + (parts.tail is not None)
    size = sum(f.n_instructions() * n for f, n in calls.items())
    part = ("static inline __attribute__((always_inline))" if size <= INLINE_LIMIT
            else "static")
    head = f"/* the parts: {size} instructions as inlined */\n#define PART {part}\n"
    if parts.basis is not None:  # one run: the four-lane partial sums are its own vectors
        return head + _weighted(parts, ny, nr, nu, helpers)
    return head + _plain(parts, ny, nr, nu, helpers)


def _plain(parts: StepParts, ny: int, nr: int, nu: int, helpers: dict[str, int]) -> str:
    nk = len(parts.columns)
    split = parts.tail is not None
    rows = parts.rows
    src = c_function(parts.first, "first", [
        "const vu* restrict s", "const double* restrict R", "const vd* restrict D",
        "vd* restrict y0", "vd* restrict k", "vd* restrict out", "vd* restrict uk"],
        ("s[{j}]", "splat(R[{j}])", "D[{j}]"),
        ("y0[{j}]", lambda j: f"k[{rows[j]}]", "out[{j} * TS]", "uk[{j}]"), helpers, "PART")
    src += c_function(parts.stage, "stage", [
        "const vd* restrict y", "const double* restrict R", "const vd* restrict D",
        "const vd* restrict u", "vd gamma", "vd param", "vd a", "vd b", "vd* restrict k"],
        ("y[{j}]", "splat(R[{j}])", "D[{j}]", "u[{j}]", "gamma", "param", "a", "b"),
        (lambda j: f"k[{rows[j]}]",), helpers, "PART")
    if parts.tail is not None:
        src += c_function(parts.tail, "tail", [
            "const vd* restrict y", "const double* restrict R", "vd gamma", "vd param",
            "vd dt", "vu* restrict sn"], ("y[{j}]", "splat(R[{j}])", "gamma", "param", "dt"),
            ("sn[{j}]",), helpers, "PART")
    ns = len(set(parts.columns))
    body = [f"  vd k[{nk}][{ny}], yi[{ny}], y0b[{ny if split else 1}];\n",
            f"  const vd dt = s[{ny + 2}];\n", "  long e;\n",
            "  const vu* y0 = %s;\n" % ("(const vu*)y0b" if split else "s"),
            "  first(s, R, D, y0b, k[0], out, uk);\n"]
    body += _stage_sums(parts, ny, nr, nu, f"  stage(yi, {{r}}, {{d}}, uk, s[{ny}], "
                        f"s[{ny + 1}], {{a}}, {{b}}, k[{{i}}]);\n", "yi" if split else "sn",
                        _still(parts, ny))
    if parts.tail is not None:
        body.append(f"  tail(yi, R + {parts.tail_column * nr}, s[{ny}], s[{ny + 1}], dt, sn);\n")
    body.append(f"  for (e = {ny}; e < {ny + 3 + 2 * ns}; ++e) sn[e] = s[e];\n")
    return src + _STEP + "".join(body) + "}\n"


def _weighted(parts: StepParts, ny: int, nr: int, nu: int, helpers: dict[str, int]) -> str:
    assert parts.basis is not None and parts.weights is not None
    t0, m, p = parts.weights
    split = parts.tail is not None
    rows, nk, ns = parts.rows, len(parts.columns), len(set(parts.columns))
    src = (_WEIGHT_LOOPS if m >= 4 else _WEIGHT_CHAINS).format(m=m, p=p)
    src += _WEIGHT_UPDATES.format(
        m=m, p=p,
        flow_expr=f"d * T[i + {m} * j] + g[i] * c[j]" if parts.damped else "g[i] * c[j]",
        step_expr=f"alpha * T[i + {m} * j] - g[i] * w[j]" if parts.damped
        else f"T[i + {m} * j] - g[i] * w[j]")
    src += c_function(parts.basis, "basis", [
        "const vu* restrict y", "const double* restrict R", "vd* restrict Phi"],
        ("y[{j}]", "splat(R[{j}])"), ("Phi[{j}]",), helpers, "PART")

    def k_at(j: int) -> str:
        return f"k[{rows[j]}]"

    if split:
        src += c_function(parts.first, "first", [
            "const vu* restrict s", "const double* restrict R", "const vd* restrict Phi",
            "const vd* restrict v", "vd tsq", "vd* restrict out", "vd* restrict uk",
            "vd* restrict alpha", "vd* restrict g", "vd* restrict w"],
            ("s[{j}]", "splat(R[{j}])", "Phi[{j}]", "v[{j}]", "tsq"),
            ("out[{j} * TS]", "uk[{j}]", "alpha[0]", "g[{j}]", "w[{j}]"), helpers, "PART")
        src += c_function(parts.stage, "stage", [
            "const vu* restrict y", "const double* restrict R", "const vd* restrict D",
            "const vd* restrict u", "vd gamma", "vd param", "vd a", "vd b",
            "const vd* restrict Phi", "const vd* restrict v", "vd* restrict k"],
            ("y[{j}]", "splat(R[{j}])", "D[{j}]", "u[{j}]", "gamma", "param", "a", "b",
             "Phi[{j}]", "v[{j}]"), (k_at,), helpers, "PART")
        assert parts.tail is not None
        src += c_function(parts.tail, "tail", [
            "const vu* restrict y", "const double* restrict R", "vd gamma", "vd param",
            "vd dt", "const vd* restrict Phi", "const vd* restrict v", "vd* restrict alpha",
            "vd* restrict g", "vd* restrict w"],
            ("y[{j}]", "splat(R[{j}])", "gamma", "param", "dt", "Phi[{j}]", "v[{j}]"),
            ("alpha[0]", "g[{j}]", "w[{j}]"), helpers, "PART")
        # the slopes read no weight (v is given), so the stages run on s's rows and the
        # weights after the first half-step, T0, are kept apart for Theta' Phi
        th = range(t0, t0 + m * p)
        tail_r = f"R + {parts.tail_column * nr}"
        body = [f"  vd k[{nk}][{ny}], yi[{ny}], T0[{m * p}], Phi[{m}], v[{p}], g[{m}], "
                f"w[{p}], alpha = splat(1.0), tsq;\n",
                f"  const vd dt = s[{ny + 2}];\n", "  long e;\n", "  const vu* y0 = s;\n",
                f"  basis(s, R, Phi);\n  tsq = uad(s + {t0}, Phi, v, 1);\n",
                "  first(s, R, Phi, v, tsq, out, uk, &alpha, g, w);\n",
                f"  wstep((vu*)T0, s + {t0}, alpha, g, w);\n",
                "  uad((const vu*)T0, Phi, v, 0);\n",
                f"  stage(s, R, D, uk, s[{ny}], s[{ny + 1}], s[{ny + 3 + parts.columns[0]}], "
                f"s[{ny + 3 + ns + parts.columns[0]}], Phi, v, k[0]);\n"]
        body += _stage_sums(parts, ny, nr, nu, (
            "  basis((const vu*)yi, {r}, Phi);\n  uad((const vu*)T0, Phi, v, 0);\n"
            f"  stage((const vu*)yi, {{r}}, {{d}}, uk, s[{ny}], s[{ny + 1}], {{a}}, {{b}}, "
            "Phi, v, k[{i}]);\n"), "sn", _still(parts, ny, th))
        body += [f"  basis(sn, {tail_r}, Phi);\n",
                 "  uad((const vu*)T0, Phi, v, 0);\n",
                 f"  tail(sn, {tail_r}, s[{ny}], s[{ny + 1}], dt, Phi, v, &alpha, g, w);\n",
                 f"  wstep(sn + {t0}, (const vu*)T0, alpha, g, w);\n"]
    else:
        src += c_function(parts.first, "first", [
            "const vu* restrict s", "const double* restrict R", "const vd* restrict D",
            "const vd* restrict Phi", "const vd* restrict v", "vd tsq", "vd* restrict k",
            "vd* restrict g", "vd* restrict c", "vd* restrict d", "vd* restrict out",
            "vd* restrict uk"],
            ("s[{j}]", "splat(R[{j}])", "D[{j}]", "Phi[{j}]", "v[{j}]", "tsq"),
            (k_at, "g[{j}]", "c[{j}]", "d[0]", "out[{j} * TS]", "uk[{j}]"), helpers, "PART")
        src += c_function(parts.stage, "stage", [
            "const vu* restrict y", "const double* restrict R", "const vd* restrict D",
            "const vd* restrict u", "vd gamma", "vd param", "vd a", "vd b",
            "const vd* restrict Phi", "const vd* restrict v", "vd* restrict k",
            "vd* restrict g", "vd* restrict c", "vd* restrict d"],
            ("y[{j}]", "splat(R[{j}])", "D[{j}]", "u[{j}]", "gamma", "param", "a", "b",
             "Phi[{j}]", "v[{j}]"), (k_at, "g[{j}]", "c[{j}]", "d[0]"), helpers, "PART")
        body = [f"  vd k[{nk}][{ny}], yi[{ny}], Phi[{m}], v[{p}], g[{m}], c[{p}], "
                "d = splat(0.0), tsq;\n",
                f"  const vd dt = s[{ny + 2}];\n", "  long e;\n", "  const vu* y0 = s;\n",
                f"  basis(s, R, Phi);\n  tsq = uad(s + {t0}, Phi, v, 1);\n",
                "  first(s, R, D, Phi, v, tsq, k[0], g, c, &d, out, uk);\n",
                f"  flow(k[0] + {t0}, g, c, d, s + {t0});\n"]
        body += _stage_sums(parts, ny, nr, nu, (
            f"  basis((const vu*)yi, {{r}}, Phi);\n  uad((const vu*)yi + {t0}, Phi, v, 0);\n"
            f"  stage((const vu*)yi, {{r}}, {{d}}, uk, s[{ny}], s[{ny + 1}], {{a}}, {{b}}, "
            "Phi, v, k[{i}], g, c, &d);\n"
            f"  flow(k[{{i}}] + {t0}, g, c, d, (const vu*)yi + {t0});\n"), "sn",
            _still(parts, ny))
    body.append(f"  for (e = {ny}; e < {ny + 3 + 2 * ns}; ++e) sn[e] = s[e];\n")
    return src + _STEP + "".join(body) + "}\n"
