/* Native reference for the "1.3x criterion" (bench/README.md): the full model, Eqs. (mot1)/(motn),
 * integrated by SUNDIALS CVODE (6.x API) with a C right-hand side and the same settings that
 * hmfreduced passes through scikits.odes 2.7.0: Adams-Moulton, fixed-point iteration with no
 * Anderson acceleration (m = 0), scalar rtol/atol, a per-output step limit, CV_NORMAL output, no
 * tstop, no initial-step or max-step setting.
 *
 *     theta_1'' = Kbar R sin(Theta - theta_1) - gamma_1 theta_1' + F sin(tau - theta_1)      (mot1)
 *     theta_n'' = Kbar R sin(Theta - theta_n) - gamma_n theta_n' + k sin(theta_1 - theta_n)  (motn)
 *
 * The mean field is computed in O(N) (one sin and one cos per oscillator) in the same order of
 * operations as hmfreduced.full._terms; on this machine the two runs take identical steps and
 * produce bit-identical states and rates (bench/results.json).
 *
 * A run has the two phases of hmfreduced.integrate.run_model, each with its own CVODE instance:
 *   1. dynamics only, y = [theta_1..theta_N, theta_1'..theta_N'] (2N states), from t0 through the
 *      listed output times (the last one is the start of the window);
 *   2. optionally the averaging window: the 2N states plus 4N + 1 accumulators
 *      d/dtau [int g P^Omega, int g P^Gamma, int g P^F, int g theta', int g] with the sub-window
 *      bump g of hmfreduced.averaging.taper, through the sub-window boundaries.
 *
 * Usage: native_cvode INPUT.txt
 * INPUT is whitespace-separated "key value(s)" text (written by bench/bench.py):
 *   N n  Kbar x  k x  F x  rtol x  atol x  max_steps n  t0 x
 *   transient_out m t_1 .. t_m      output times of phase 1 (m >= 1)
 *   window_out    m t_1 .. t_m      sub-window boundaries after t_transient (m = 0: no window)
 *   tau0 x  sub_len x  n_sub n      taper geometry: window start (hmfreduced passes the requested
 *                                   transient; phase 2 itself starts at the last transient output)
 *   bump_norm x                     hmfreduced.averaging.BUMP_NORM
 *   max_order q                     CVodeSetMaxOrd (0: CVODE's default, 12 for Adams, as hmfreduced)
 *   gamma v_1 .. v_N                damping, oscillator 1 first
 *   y0 v_1 .. v_2N                  initial state at t0
 * rtol/atol are used as given: bench.py writes the float32-rounded values scikits.odes hands CVODE.
 * Output (stdout, one JSON object): per phase the CVode-loop wall time ("solve_s"), the time of
 * creating and configuring the solver ("setup_s"), steps, rhs evaluations, error-test failures,
 * nonlinear iterations and convergence failures; the wall and CPU time of both phases together
 * ("total_s", "total_cpu_s"); the accumulators at the window start and at every boundary
 * ("boundary_acc"), and the final dynamical state.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>


typedef struct {
    long N;
    double Kbar, k, F;
    double *gamma;
    int acc;
    double tau0, sub_len, bump_norm;
    long n_sub;
    double *sn, *cn;
} Model;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static double cpu_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* hmfreduced.averaging.taper; bump_norm = int_0^1 exp(-1/(x(1-x))) dx = averaging.BUMP_NORM */
static double taper(double tau, double tau0, double sub_len, long n_sub, double bump_norm) {
    double x = (tau - tau0) / sub_len;
    if (x <= 0.0 || x >= (double)n_sub) return 0.0;
    x = x - floor(x);
    if (x <= 0.0 || x >= 1.0) return 0.0;
    return exp(-1.0 / (x * (1.0 - x))) / (bump_norm * sub_len);
}

static int rhs(sunrealtype tau, N_Vector yv, N_Vector ydv, void *user_data) {
    Model *m = (Model *)user_data;
    const long N = m->N;
    const double *y = N_VGetArrayPointer(yv);
    double *ydot = N_VGetArrayPointer(ydv);
    const double *theta = y, *p = y + N;
    double *sn = m->sn, *cn = m->cn;
    double C = 0.0, S = 0.0;
    for (long n = 0; n < N; n++) {
        sn[n] = sin(theta[n]);
        cn[n] = cos(theta[n]);
    }
    for (long n = 1; n < N; n++) {
        C += cn[n];
        S += sn[n];
    }
    C /= (double)(N - 1);
    S /= (double)(N - 1);
    const double s1 = sn[0], c1 = cn[0];
    const double g = m->acc ? taper(tau, m->tau0, m->sub_len, m->n_sub, m->bump_norm) : 0.0;
    for (long n = 0; n < N; n++) {
        const double fO = m->Kbar * (S * cn[n] - C * sn[n]);
        const double fG = -m->gamma[n] * p[n];
        const double fF = n == 0 ? m->F * sin(tau - theta[0]) : m->k * (s1 * cn[n] - c1 * sn[n]);
        ydot[n] = p[n];
        ydot[N + n] = fO + fG + fF;
        if (m->acc) {
            const double gp = g * p[n];
            ydot[2 * N + n] = fO * gp;
            ydot[3 * N + n] = fG * gp;
            ydot[4 * N + n] = fF * gp;
            ydot[5 * N + n] = gp;
        }
    }
    if (m->acc) ydot[6 * N] = g;
    return 0;
}

static void die(const char *what) {
    fprintf(stderr, "native_cvode: %s\n", what);
    exit(2);
}

static void expect(FILE *f, const char *key) {
    char buf[64];
    if (fscanf(f, "%63s", buf) != 1 || strcmp(buf, key) != 0) {
        fprintf(stderr, "native_cvode: expected key '%s' in the input, got '%s'\n", key, buf);
        exit(2);
    }
}

static double read_d(FILE *f, const char *key) {
    double v;
    expect(f, key);
    if (fscanf(f, "%lf", &v) != 1) die("could not read a number");
    return v;
}

static double *read_list(FILE *f, const char *key, long *m) {
    expect(f, key);
    if (fscanf(f, "%ld", m) != 1 || *m < 0) die("could not read a list length");
    double *a = malloc((size_t)(*m > 0 ? *m : 1) * sizeof(double));
    for (long i = 0; i < *m; i++)
        if (fscanf(f, "%lf", &a[i]) != 1) die("could not read a list entry");
    return a;
}

static double *read_n(FILE *f, const char *key, long n) {
    expect(f, key);
    double *a = malloc((size_t)n * sizeof(double));
    for (long i = 0; i < n; i++)
        if (fscanf(f, "%lf", &a[i]) != 1) die("could not read an array entry");
    return a;
}

typedef struct {
    double setup_s, solve_s;
    long nsteps, nfev, netf, nni, nncf;
    int flag;
    double t_fail;
} PhaseStats;

/* Integrate y (length n, updated in place) from t0 through the output times; when record is
 * non-NULL the accumulator block y[2N:] is copied there after every output. */
static PhaseStats run_phase(SUNContext ctx, Model *m, double *y, long n, double t0, const double *tout,
                            long n_out, double rtol, double atol, long max_steps, int max_order,
                            double *record) {
    PhaseStats st = {0};
    double c0 = now();
    N_Vector yv = N_VNew_Serial(n, ctx);
    memcpy(N_VGetArrayPointer(yv), y, (size_t)n * sizeof(double));
    void *mem = CVodeCreate(CV_ADAMS, ctx);
    if (!mem) die("CVodeCreate failed");
    if (CVodeInit(mem, rhs, t0, yv) != CV_SUCCESS) die("CVodeInit failed");
    if (CVodeSStolerances(mem, rtol, atol) != CV_SUCCESS) die("CVodeSStolerances failed");
    CVodeSetUserData(mem, m);
    CVodeSetMaxNumSteps(mem, max_steps);
    if (max_order > 0) CVodeSetMaxOrd(mem, max_order);
    SUNNonlinearSolver nls = SUNNonlinSol_FixedPoint(yv, 0, ctx);
    if (CVodeSetNonlinearSolver(mem, nls) != CV_SUCCESS) die("CVodeSetNonlinearSolver failed");
    double c1 = now();
    const long N = m->N;
    for (long i = 0; i < n_out; i++) {
        double tret;
        int flag = CVode(mem, tout[i], yv, &tret, CV_NORMAL);
        if (flag < 0) {
            st.flag = flag;
            st.t_fail = tret;
            break;
        }
        if (record) memcpy(record + i * (4 * N + 1), N_VGetArrayPointer(yv) + 2 * N, (size_t)(4 * N + 1) * sizeof(double));
    }
    st.solve_s = now() - c1;
    st.setup_s = c1 - c0;
    CVodeGetNumSteps(mem, &st.nsteps);
    CVodeGetNumRhsEvals(mem, &st.nfev);
    CVodeGetNumErrTestFails(mem, &st.netf);
    CVodeGetNumNonlinSolvIters(mem, &st.nni);
    CVodeGetNumNonlinSolvConvFails(mem, &st.nncf);
    memcpy(y, N_VGetArrayPointer(yv), (size_t)n * sizeof(double));
    CVodeFree(&mem);
    SUNNonlinSolFree(nls);
    N_VDestroy(yv);
    return st;
}

static void print_phase(const char *name, PhaseStats st) {
    printf("\"%s\": {\"setup_s\": %.9g, \"solve_s\": %.9g, \"nsteps\": %ld, \"nfev\": %ld, \"netf\": %ld, "
           "\"nni\": %ld, \"nncf\": %ld, \"flag\": %d, \"t_fail\": %.17g}",
           name, st.setup_s, st.solve_s, st.nsteps, st.nfev, st.netf, st.nni, st.nncf, st.flag, st.t_fail);
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s INPUT.txt\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "r");
    if (!f) die("cannot open the input file");
    Model m = {0};
    m.N = (long)read_d(f, "N");
    if (m.N < 2) die("N must be >= 2");
    m.Kbar = read_d(f, "Kbar");
    m.k = read_d(f, "k");
    m.F = read_d(f, "F");
    double rtol = read_d(f, "rtol"), atol = read_d(f, "atol");
    long max_steps = (long)read_d(f, "max_steps");
    double t0 = read_d(f, "t0");
    long n_tr, n_win;
    double *t_tr = read_list(f, "transient_out", &n_tr);
    double *t_win = read_list(f, "window_out", &n_win);
    double tau0 = read_d(f, "tau0");
    m.sub_len = read_d(f, "sub_len");
    m.n_sub = (long)read_d(f, "n_sub");
    m.bump_norm = read_d(f, "bump_norm");
    int max_order = (int)read_d(f, "max_order");
    m.gamma = read_n(f, "gamma", m.N);
    double *y0 = read_n(f, "y0", 2 * m.N);
    fclose(f);
    if (n_tr < 1) die("transient_out needs at least one time (the window start)");

    const long N = m.N;
    m.sn = malloc((size_t)N * sizeof(double));
    m.cn = malloc((size_t)N * sizeof(double));
    SUNContext ctx;
    if (SUNContext_Create(NULL, &ctx) != 0) die("SUNContext_Create failed");

    double *y = calloc((size_t)(6 * N + 1), sizeof(double));
    memcpy(y, y0, (size_t)(2 * N) * sizeof(double));
    double w0 = now(), cpu0 = cpu_now();
    m.acc = 0;
    PhaseStats tr = run_phase(ctx, &m, y, 2 * N, t0, t_tr, n_tr, rtol, atol, max_steps, max_order, NULL);
    PhaseStats win = {0};
    double *record = NULL;
    if (tr.flag == 0 && n_win > 0) {
        m.acc = 1;
        m.tau0 = tau0;
        record = calloc((size_t)(n_win * (4 * N + 1)), sizeof(double));
        win = run_phase(ctx, &m, y, 6 * N + 1, t_tr[n_tr - 1], t_win, n_win, rtol, atol, max_steps, max_order, record);
    }
    double total = now() - w0, total_cpu = cpu_now() - cpu0;

    printf("{\"N\": %ld, \"total_s\": %.9g, \"total_cpu_s\": %.9g, ", N, total, total_cpu);
    print_phase("transient", tr);
    printf(", ");
    print_phase("window", win);
    printf(", \"y_final\": [");
    for (long i = 0; i < 2 * N; i++) printf(i ? ", %.17g" : "%.17g", y[i]);
    printf("], \"boundary_acc\": [");
    if (record) {
        for (long j = 0; j <= n_win; j++) { /* row 0: zeros at the window start */
            printf(j ? ", [" : "[");
            for (long i = 0; i < 4 * N + 1; i++)
                printf(i ? ", %.17g" : "%.17g", j == 0 ? 0.0 : record[(j - 1) * (4 * N + 1) + i]);
            printf("]");
        }
    }
    printf("]}\n");
    SUNContext_Free(&ctx);
    free(y);
    free(y0);
    free(record);
    free(m.sn);
    free(m.cn);
    free(m.gamma);
    free(t_tr);
    free(t_win);
    return (tr.flag < 0 || win.flag < 0) ? 1 : 0;
}
