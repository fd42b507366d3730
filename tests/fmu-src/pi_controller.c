/*
 * A PI speed controller as a co-simulation FMU, for gradbed's tests (tests/fmu.rs).
 *
 * Built by the tests with
 *   gcc -shared -fPIC -O2 -ffp-contract=off -DFMI_MAJOR=2|3 [-DONCE_PER_PROCESS] -o pi.so pi_controller.c
 * and packed with a modelDescription.xml the tests write. The few FMI types and
 * functions it needs are declared here (no FMI header is used): an instance is a
 * pointer, a value reference an unsigned int, a status an int (0 OK, 1 Warning,
 * 2 Discard, 3 Error, 4 Fatal), FMI 2.0's Boolean an int and FMI 3.0's a C bool.
 *
 * The law, at each step of size h (the same operations, in the same order, as the Rust
 * PI in tests/fmu.rs; -ffp-contract=off keeps the compiler from fusing them):
 *   e = reference - speed;  integral = integral + e * h;  u = kp * e + ki * integral
 *   pedal = min(u, 1) if u > 0 else 0;  brake = min(-u, 1) if u < 0 else 0
 * Parameters fail_at_s (>= 0: from the step whose communication point is within half a
 * step of it or later, DoStep returns fail_status instead) and fail_status let the tests make a step fail.
 *
 * Value references: 1 speed_mps, 2 reference_mps (inputs); 3 pedal, 4 brake, 5 u
 * (outputs); 6 kp, 7 ki, 8 fail_at_s (Real parameters); 9 fail_status (Integer
 * parameter); 10 grade_rad (an input, ignored: the tests map to it).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

typedef struct {
    double speed, reference, grade;
    double pedal, brake, u;
    double kp, ki, fail_at_s;
    int fail_status;
    double integral;
} Pi;

static int live_instances = 0;

static void *make(void) {
#ifdef ONCE_PER_PROCESS
    /* The FMU says canBeInstantiatedOnlyOncePerProcess: a second live instance is
       refused, so a host that does not serialize them fails. */
    if (__atomic_fetch_add(&live_instances, 1, __ATOMIC_SEQ_CST) != 0) {
        __atomic_fetch_sub(&live_instances, 1, __ATOMIC_SEQ_CST);
        return NULL;
    }
#else
    __atomic_fetch_add(&live_instances, 1, __ATOMIC_SEQ_CST);
#endif
    Pi *p = calloc(1, sizeof(Pi));
    p->kp = 0.5;
    p->ki = 0.1;
    p->fail_at_s = -1.0;
    p->fail_status = 3;
    return p;
}

static void release(void *c) {
    if (c) {
        free(c);
        __atomic_fetch_sub(&live_instances, 1, __ATOMIC_SEQ_CST);
    }
}

static double *real_at(Pi *p, unsigned int vr) {
    switch (vr) {
    case 1: return &p->speed;
    case 2: return &p->reference;
    case 3: return &p->pedal;
    case 4: return &p->brake;
    case 5: return &p->u;
    case 6: return &p->kp;
    case 7: return &p->ki;
    case 8: return &p->fail_at_s;
    case 10: return &p->grade;
    default: return NULL;
    }
}

static int set_reals(void *c, const unsigned int vr[], size_t n, const double v[]) {
    for (size_t k = 0; k < n; k++) {
        double *slot = real_at((Pi *)c, vr[k]);
        if (!slot) return 3;
        *slot = v[k];
    }
    return 0;
}

static int get_reals(void *c, const unsigned int vr[], size_t n, double v[]) {
    for (size_t k = 0; k < n; k++) {
        double *slot = real_at((Pi *)c, vr[k]);
        if (!slot) return 3;
        v[k] = *slot;
    }
    return 0;
}

static int set_ints(void *c, const unsigned int vr[], size_t n, const int v[]) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != 9) return 3;
        ((Pi *)c)->fail_status = v[k];
    }
    return 0;
}

static int step(void *c, double t, double h) {
    Pi *p = (Pi *)c;
    if (p->fail_at_s >= 0.0 && t + 0.5 * h >= p->fail_at_s) return p->fail_status;
    double e = p->reference - p->speed;
    p->integral = p->integral + e * h;
    double u = p->kp * e + p->ki * p->integral;
    p->u = u;
    p->pedal = u > 0.0 ? (u < 1.0 ? u : 1.0) : 0.0;
    p->brake = u < 0.0 ? (-u < 1.0 ? -u : 1.0) : 0.0;
    return 0;
}

#if FMI_MAJOR == 2

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }
void *fmi2Instantiate(const char *name, int type, const char *guid, const char *resources,
                      const void *callbacks, int visible, int logging) {
    (void)name; (void)resources; (void)callbacks; (void)visible; (void)logging;
    if (type != 1) return NULL; /* co-simulation only */
    (void)guid;
    return make();
}
void fmi2FreeInstance(void *c) { release(c); }
int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return 0;
}
int fmi2SetupExperiment(void *c, int tol_defined, double tol, double start, int stop_defined, double stop) {
    (void)c; (void)tol_defined; (void)tol; (void)start; (void)stop_defined; (void)stop;
    return 0;
}
int fmi2EnterInitializationMode(void *c) { (void)c; return 0; }
int fmi2ExitInitializationMode(void *c) { (void)c; return 0; }
int fmi2Terminate(void *c) { (void)c; return 0; }
int fmi2Reset(void *c) { (void)c; return 0; }
int fmi2SetReal(void *c, const unsigned int vr[], size_t n, const double v[]) { return set_reals(c, vr, n, v); }
int fmi2GetReal(void *c, const unsigned int vr[], size_t n, double v[]) { return get_reals(c, vr, n, v); }
int fmi2SetInteger(void *c, const unsigned int vr[], size_t n, const int v[]) { return set_ints(c, vr, n, v); }
int fmi2SetBoolean(void *c, const unsigned int vr[], size_t n, const int v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? 0 : 3;
}
int fmi2DoStep(void *c, double t, double h, int no_prior_state) {
    (void)no_prior_state;
    return step(c, t, h);
}

#elif FMI_MAJOR == 3

const char *fmi3GetVersion(void) { return "3.0"; }
void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resources, bool visible,
                                  bool logging, bool event_mode, bool early_return,
                                  const unsigned int required[], size_t n_required, void *env,
                                  void *log_message, void *intermediate_update) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)event_mode;
    (void)early_return; (void)required; (void)n_required; (void)env; (void)log_message;
    (void)intermediate_update;
    return make();
}
void fmi3FreeInstance(void *c) { release(c); }
int fmi3SetDebugLogging(void *c, bool on, size_t n, const char *const cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return 0;
}
int fmi3EnterInitializationMode(void *c, bool tol_defined, double tol, double start, bool stop_defined, double stop) {
    (void)c; (void)tol_defined; (void)tol; (void)start; (void)stop_defined; (void)stop;
    return 0;
}
int fmi3ExitInitializationMode(void *c) { (void)c; return 0; }
int fmi3Terminate(void *c) { (void)c; return 0; }
int fmi3Reset(void *c) { (void)c; return 0; }
int fmi3SetFloat64(void *c, const unsigned int vr[], size_t n, const double v[], size_t nv) {
    return nv == n ? set_reals(c, vr, n, v) : 3;
}
int fmi3GetFloat64(void *c, const unsigned int vr[], size_t n, double v[], size_t nv) {
    return nv == n ? get_reals(c, vr, n, v) : 3;
}
int fmi3SetInt32(void *c, const unsigned int vr[], size_t n, const int32_t v[], size_t nv) {
    return nv == n ? set_ints(c, vr, n, (const int *)v) : 3;
}
int fmi3SetBoolean(void *c, const unsigned int vr[], size_t n, const bool v[], size_t nv) {
    (void)c; (void)vr; (void)v; (void)nv;
    return n == 0 ? 0 : 3;
}
int fmi3DoStep(void *c, double t, double h, bool no_prior_state, bool *event_needed, bool *terminate,
               bool *early_return, double *last_successful_s) {
    (void)no_prior_state;
    *event_needed = false;
    *terminate = false;
    *early_return = false;
    int status = step(c, t, h);
    *last_successful_s = status == 0 ? t + h : t;
    return status;
}

#else
#error "build with -DFMI_MAJOR=2 or -DFMI_MAJOR=3"
#endif
