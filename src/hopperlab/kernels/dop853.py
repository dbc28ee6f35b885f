"""Dormand–Prince 8(5,3): the tableau, the step-size control and the dense output.

Everything here follows scipy's ``scipy.integrate.DOP853`` (BSD licence; itself a port of
Hairer's Fortran code): the coefficients below are scipy's ``dop853_coefficients`` to the last
bit (checked by ``tests/test_dop853.py``), ``initial_step`` is its ``select_initial_step``,
``error_norm`` and ``step_factor`` its error estimate and controller, ``interpolant`` and
``dense`` its 7th-order dense output. They are written here rather than imported so that
importing hopperlab does not import scipy.integrate.

The helpers read and write whole arrays by row (never a view of one), so that the compiled
stance loop makes no reference-count traffic.
"""

import numpy as np

from .jit import njit

N_STAGES = 12  # stages of a step; stage 12 is the field at the new state (FSAL)
N_STAGES_EXTENDED = 16  # with the three more the dense output needs
ORDER = 8
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0
EPS = 2.220446049250313e-16

C = np.array([
    0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
    0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571,
    1.0, 1.0, 0.1, 0.2, 0.7777777777777778])

_A_ROWS = (  # the non-zero A[s, m] of each row s, as (m, A[s, m]); row 12 is the weights B
    (),
    ((0, 0.05260015195876773),),
    ((0, 0.0197250569845379), (1, 0.0591751709536137)),
    ((0, 0.02958758547680685), (2, 0.08876275643042054)),
    ((0, 0.2413651341592667), (2, -0.8845494793282861), (3, 0.924834003261792)),
    ((0, 0.037037037037037035), (3, 0.17082860872947386), (4, 0.12546768756682242)),
    ((0, 0.037109375), (3, 0.17025221101954405), (4, 0.06021653898045596),
     (5, -0.017578125)),
    ((0, 0.03709200011850479), (3, 0.17038392571223998), (4, 0.10726203044637328),
     (5, -0.015319437748624402), (6, 0.008273789163814023)),
    ((0, 0.6241109587160757), (3, -3.3608926294469414), (4, -0.868219346841726),
     (5, 27.59209969944671), (6, 20.154067550477894), (7, -43.48988418106996)),
    ((0, 0.47766253643826434), (3, -2.4881146199716677), (4, -0.590290826836843),
     (5, 21.230051448181193), (6, 15.279233632882423), (7, -33.28821096898486),
     (8, -0.020331201708508627)),
    ((0, -0.9371424300859873), (3, 5.186372428844064), (4, 1.0914373489967295),
     (5, -8.149787010746927), (6, -18.52006565999696), (7, 22.739487099350505),
     (8, 2.4936055526796523), (9, -3.0467644718982196)),
    ((0, 2.273310147516538), (3, -10.53449546673725), (4, -2.0008720582248625),
     (5, -17.9589318631188), (6, 27.94888452941996), (7, -2.8589982771350235),
     (8, -8.87285693353063), (9, 12.360567175794303), (10, 0.6433927460157636)),
    ((0, 0.054293734116568765), (5, 4.450312892752409), (6, 1.8915178993145003),
     (7, -5.801203960010585), (8, 0.3111643669578199), (9, -0.1521609496625161),
     (10, 0.20136540080403034), (11, 0.04471061572777259)),
    ((0, 0.056167502283047954), (6, 0.25350021021662483), (7, -0.2462390374708025),
     (8, -0.12419142326381637), (9, 0.15329179827876568), (10, 0.00820105229563469),
     (11, 0.007567897660545699), (12, -0.008298)),
    ((0, 0.03183464816350214), (5, 0.028300909672366776), (6, 0.053541988307438566),
     (7, -0.05492374857139099), (10, -0.00010834732869724932), (11, 0.0003825710908356584),
     (12, -0.00034046500868740456), (13, 0.1413124436746325)),
    ((0, -0.42889630158379194), (5, -4.697621415361164), (6, 7.683421196062599),
     (7, 4.06898981839711), (8, 0.3567271874552811), (12, -0.0013990241651590145),
     (13, 2.9475147891527724), (14, -9.15095847217987)),
)
A = np.zeros((N_STAGES_EXTENDED, N_STAGES_EXTENDED))
for _s, _row in enumerate(_A_ROWS):
    for _m, _a in _row:
        A[_s, _m] = _a

E3 = np.array([
    -0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
    -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
    0.02265179219836082, 0.0])
E5 = np.array([
    0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
    1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
    -0.022355307863886294, 0.0])
D = np.array([
    [-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917,
     2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883,
     0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356,
     -4.436036387594894],
    [10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028,
     -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398,
     -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448,
     35.81684148639408],
    [19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758,
     527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838,
     0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716,
     11.99229113618279],
    [-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455,
     357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623,
     29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544,
     -149.72683625798564],
])

_NS = N_STAGES
_NSE = N_STAGES_EXTENDED


@njit(cache=True, inline="always")
def stage_state(K, s, x, h, out, n):
    """out = x + h Σ_{m<s} A[s, m] K[m] (first n components): the state at stage s; with
    s = 12 the step's new state."""
    for j in range(n):
        out[j] = x[j]
    for m in range(s):
        a = h * A[s, m]
        if a != 0.0:
            for j in range(n):
                out[j] += a * K[m, j]


@njit(cache=True, inline="always")
def initial_step_trial(y, f0, rtol, atol):
    """The first trial step h0 of scipy's ``select_initial_step``, and the norm d1 of f0."""
    d0 = 0.0
    d1 = 0.0
    for j in range(6):
        sc = atol + abs(y[j]) * rtol
        d0 += (y[j] / sc) ** 2
        d1 += (f0[j] / sc) ** 2
    d0 = np.sqrt(d0 / 6.0)
    d1 = np.sqrt(d1 / 6.0)
    return (1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1), d1


@njit(cache=True, inline="always")
def initial_step(y, f0, f1, h0, d1, rtol, atol):
    """scipy's ``select_initial_step`` (order 8) from f0 = f(y) and f1 = f(y + h0 f0)."""
    d2 = 0.0
    for j in range(6):
        d2 += ((f1[j] - f0[j]) / (atol + abs(y[j]) * rtol)) ** 2
    d2 = np.sqrt(d2 / 6.0) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / ORDER)
    return min(100.0 * h0, h1)


@njit(cache=True, inline="always")
def error_norm(K, y, y_new, h, rtol, atol):
    """The step's error estimate: scipy's blend of the 5th- and 3rd-order estimates, in the
    RMS norm scaled by atol + rtol·max(|y|, |y_new|) (6 components)."""
    e5 = 0.0
    e3 = 0.0
    for j in range(6):
        sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
        a5 = 0.0
        a3 = 0.0
        for m in range(_NS + 1):
            a5 += K[m, j] * E5[m]
            a3 += K[m, j] * E3[m]
        e5 += (a5 / sc) ** 2
        e3 += (a3 / sc) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return h * e5 / np.sqrt((e5 + 0.01 * e3) * 6.0)


@njit(cache=True, inline="always")
def step_factor(err, rejected):
    """The factor on the step size after a step with error ``err``: growth (capped at 1
    after a rejection in the same step) when err < 1, else the shrink of a rejected step."""
    if err < 1.0:
        f = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
        return min(1.0, f) if rejected else f
    return max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)


@njit(cache=True, inline="always")
def too_small(h_abs, t):
    """A step below ten units in the last place of t (scipy's test, with ε·t ≥ ulp(t) in
    place of ``nextafter``) cannot advance the time."""
    return h_abs <= 10.0 * EPS * abs(t)


@njit(cache=True, inline="always")
def interpolant(F, K, x_old, x_new, h, n):
    """Coefficients (rows 0..6 of F) of the dense output of the last step, first n
    components; K holds all 16 stages."""
    for j in range(n):
        dy = x_new[j] - x_old[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2.0 * dy - h * (K[_NS, j] + K[0, j])
        for p in range(4):
            acc = 0.0
            for m in range(_NSE):
                acc += D[p, m] * K[m, j]
            F[3 + p, j] = h * acc


@njit(cache=True, inline="always")
def dense(F, x_old, x, n, out):
    """The dense output at fraction x of the last step, first n components."""
    for j in range(n):
        y = 0.0
        for i in range(7):
            y += F[6 - i, j]
            if i % 2 == 0:
                y *= x
            else:
                y *= 1.0 - x
        out[j] = y + x_old[j]
