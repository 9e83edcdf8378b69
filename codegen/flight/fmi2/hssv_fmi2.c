/*
 * The FMI 2.0 co-simulation wrapper of the HSSV FMUs (hssv export-fmu, docs/fmu.md), around
 * the CasADi-generated C of the project's graphs (hssv_fmu_gen.c) and the sizes, value
 * references and start values written beside it by hssv_casadi/flight/fmu.py
 * (hssv_fmu_config.h). Two kinds, chosen there:
 *   HSSV_FMU_KIND_PLANT   the plant with its servos (angle and rate limits), the planing force:
 *                         inputs delta_c_cmd, delta_f_cmd, d_w held over a communication step
 *   HSSV_FMU_KIND_CL      the closed loop (plant, servos, the controller of the raw parameters:
 *                         state feedback, LESO/LADRC, anti-windup, reference, disturbance)
 * fmi2DoStep advances the project's fixed-step RK4 at the step dt (a parameter; the
 * communication step must be a whole number of them) from the grid time t0 + k dt, exactly as
 * the compiled simulator does (codegen/scalar_loop.h): the same generated step on the same
 * values, so the trajectories agree bit for bit. A state that leaves its bound (the
 * simulator's DEFAULT_BOUNDS) or is not finite ends the run with fmi2Error, as the simulator
 * raises SimulationDiverged. No FMU state save/restore, no directional derivatives.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hssv_fmu_gen.h"
#include "hssv_fmu_config.h"

typedef int (*step_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                       casadi_real *w, int mem);

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR };

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging, state;
    double r[HSSV_FMU_NR];       /* every Real variable, by value reference */
    double p[HSSV_NP], pd[HSSV_NPD];
    double x[HSSV_FMU_NX], xn[HSSV_FMU_NX], sig[HSSV_FMU_NSIG_ALL];
    double t0, dt;
    long k;                      /* the grid index of the current time t0 + k dt */
    int next_valid;              /* xn, sig: the step from (x, k) with the current inputs */
    step_fn step;
    casadi_int iw[HSSV_FMU_SZ_IW];
    casadi_real w[HSSV_FMU_SZ_W];
} inst_t;

static void logf_(inst_t *m, fmi2Status st, const char *cat, const char *fmt, double a,
                  double b) {
    char msg[512];
    if (!m->cb.logger) return;
    if (st == fmi2OK && !m->logging) return;
    snprintf(msg, sizeof msg, fmt, a, b);
    m->cb.logger(m->cb.componentEnvironment, m->name, st, cat, "%s", msg);
}

static fmi2Status fail(inst_t *m, const char *fmt, double a, double b) {
    logf_(m, fmi2Error, "logStatusError", fmt, a, b);
    m->state = ST_ERROR;
    return fmi2Error;
}

static fmi2Status fail_param(inst_t *m, int i, double v, const char *allowed) {
    char msg[256];
    snprintf(msg, sizeof msg, "parameter %s = %.17g is not allowed: expected %s",
             hssv_fmu_p_names[i], v, allowed);
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Error,
                                   "logStatusError", "%s", msg);
    m->state = ST_ERROR;
    return fmi2Error;
}

/* The raw parameters as hssv_casadi.model.params.check_vectors checks them (the rules of
 * RAW_ENTRY_RULES, the magnitude window, sigma's bound, no_lag without actuator gains), so
 * that an importer's value the Python paths refuse is refused here, naming the parameter. */
static fmi2Status check_params(inst_t *m) {
    int i;
    for (i = 0; i < HSSV_NP; ++i) {
        double v = m->p[i];
        if (!(fabs(v) <= HSSV_MAX_MAGNITUDE))
            return fail_param(m, i, v, "a finite number of magnitude <= 1e12");
        switch (hssv_fmu_p_rule[i]) {
        case 1: if (!(v >= 0.0)) return fail_param(m, i, v, "a number >= 0"); break;
        case 2: if (!(v >= HSSV_MIN_POSITIVE)) return fail_param(m, i, v, "a number > 0"); break;
        case 3: if (v != 0.0 && v != 1.0) return fail_param(m, i, v, "0 or 1"); break;
        case 4: if (v != 1.0 && v != -1.0) return fail_param(m, i, v, "+1 or -1"); break;
        case 5: if (!(fabs(v) >= HSSV_MIN_POSITIVE)) return fail_param(m, i, v, "a number != 0");
                break;
        default: break;
        }
    }
    if (!(m->p[HSSV_P_SIGMA] < HSSV_SIGMA_BELOW))
        return fail_param(m, HSSV_P_SIGMA, m->p[HSSV_P_SIGMA],
                          "sigma < 0.64 (a positive cavity half-length)");
    if (m->p[HSSV_P_LAG_ON] == 0.0)
        for (i = 0; i < HSSV_FMU_N_NOLAG_ZERO; ++i)
            if (m->p[hssv_fmu_no_lag_zero[i]] != 0.0)
                return fail_param(m, hssv_fmu_no_lag_zero[i], m->p[hssv_fmu_no_lag_zero[i]],
                                  "0 with lag_on = 0 (no_lag has no actuator states)");
    return fmi2OK;
}

static void set_start(inst_t *m) {
    memcpy(m->r, hssv_fmu_start, sizeof m->r);
    memcpy(m->p, hssv_fmu_p_default, sizeof m->p);
    m->t0 = 0.0;
    m->k = 0;
    m->next_valid = 0;
}

#if HSSV_FMU_KIND == HSSV_FMU_KIND_CL
/* The simulator's choice (scalar_loop.h hssv_step_for): the step specialised for the servo
 * mode of p when it is the mode the FMU was exported with (HSSV_FMU_MODE_STEP, its flags
 * HSSV_FMU_MODE_LIMITS_ON, HSSV_FMU_MODE_LAG_ON), else the general step: bitwise the same
 * results, the specialised one has fewer instructions. */
static step_fn step_for(const double *p) {
    int limits_on = p[HSSV_P_LIMITS_ON] > 0.5, lag_on = p[HSSV_P_LAG_ON] > 0.5;
    if (limits_on == HSSV_FMU_MODE_LIMITS_ON && lag_on == HSSV_FMU_MODE_LAG_ON)
        return HSSV_FMU_MODE_STEP;
    return hssv_step_pd;
}
#endif

/* One RK4 step from (m->x, t0 + k dt) into m->xn and the signals at its start into m->sig. */
static int one_step(inst_t *m) {
    const casadi_real *arg[HSSV_FMU_SZ_ARG];
    casadi_real *res[HSSV_FMU_SZ_RES];
    double t = m->t0 + (double)m->k * m->dt, dt = m->dt;
    int i;
    for (i = 0; i < HSSV_FMU_SZ_ARG; ++i) arg[i] = 0;
    for (i = 0; i < HSSV_FMU_SZ_RES; ++i) res[i] = 0;
#if HSSV_FMU_KIND == HSSV_FMU_KIND_PLANT
    (void)t;
    arg[0] = m->x;
    arg[1] = m->r + HSSV_FMU_VR_U;
    arg[2] = &dt;
    arg[3] = m->pd;
#else
    arg[0] = m->x;
    arg[1] = &t;
    arg[2] = &dt;
    arg[3] = m->pd;
#endif
    res[0] = m->xn;
    res[1] = m->sig;
    return m->step(arg, res, m->iw, m->w, 0);
}

/* The outputs at the current time: the states and the signals at the start of the next step
 * (the simulator's signals row k), computed once and kept for that step. */
static fmi2Status refresh_outputs(inst_t *m) {
    int i;
    if (!m->next_valid) {
        if (one_step(m)) return fail(m, "the generated step failed at t = %g s%.0f",
                                     m->t0 + (double)m->k * m->dt, 0.0);
        m->next_valid = 1;
    }
    for (i = 0; i < HSSV_FMU_NX; ++i) m->r[HSSV_FMU_VR_X + i] = m->x[i];
    for (i = 0; i < HSSV_FMU_NSIG; ++i) m->r[HSSV_FMU_VR_SIG + i] = m->sig[hssv_fmu_sig_index[i]];
    return fmi2OK;
}

static int is_vr(fmi2ValueReference vr, int first, int count) {
    return (int)vr >= first && (int)vr < first + count;
}

/* ---- common functions ---------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    ((inst_t *)c)->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    inst_t *m;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, HSSV_FMU_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "%s", fmuType != fmi2CoSimulation
                              ? "this FMU is for co-simulation only"
                              : "GUID does not match this FMU's modelDescription.xml");
        return NULL;
    }
    m = (inst_t *)functions->allocateMemory(1, sizeof(inst_t));
    if (!m) return NULL;
    memset(m, 0, sizeof *m);
    m->cb = *functions;
    snprintf(m->name, sizeof m->name, "%s", instanceName ? instanceName : "hssv");
    m->logging = loggingOn ? 1 : 0;
    m->state = ST_INSTANTIATED;
    set_start(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    inst_t *m = (inst_t *)c;
    if (m) m->cb.freeMemory(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    inst_t *m = (inst_t *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (m->state != ST_INSTANTIATED) return fail(m, "fmi2SetupExperiment out of order%.0f%.0f",
                                                 0.0, 0.0);
    if (!isfinite(startTime)) return fail(m, "startTime %g: a finite time%.0f", startTime, 0.0);
    m->t0 = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    inst_t *m = (inst_t *)c;
    if (m->state != ST_INSTANTIATED)
        return fail(m, "fmi2EnterInitializationMode out of order%.0f%.0f", 0.0, 0.0);
    m->state = ST_INIT;
    return fmi2OK;
}

/* The parameters and the initial state are read here: refused (fmi2Error, named in the log)
 * as the Python paths refuse them (check_params), non-finite ones, a dt not above zero, before
 * any step. */
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    inst_t *m = (inst_t *)c;
    const casadi_real *arg[HSSV_FMU_SZ_ARG];
    casadi_real *res[HSSV_FMU_SZ_RES];
    int i;
    if (m->state != ST_INIT)
        return fail(m, "fmi2ExitInitializationMode out of order%.0f%.0f", 0.0, 0.0);
    for (i = 0; i < HSSV_FMU_NR; ++i)
        if (!isfinite(m->r[i]))
            return fail(m, "the variable of value reference %.0f is %g: a finite number", i,
                        m->r[i]);
    for (i = 0; i < HSSV_FMU_NPX; ++i) m->p[hssv_fmu_p_index[i]] = m->r[HSSV_FMU_VR_PX + i];
    if (check_params(m) != fmi2OK) return fmi2Error;
    m->dt = m->r[HSSV_FMU_VR_DT];
    if (!(m->dt > 0.0)) return fail(m, "dt = %g s: the RK4 step must be > 0%.0f", m->dt, 0.0);
    for (i = 0; i < HSSV_FMU_NX; ++i) {
        m->x[i] = m->r[HSSV_FMU_VR_X0 + i];
        if (!(fabs(m->x[i]) <= hssv_fmu_bound[i])) {   /* the simulator: diverged at t0 */
            char what[160];
            snprintf(what, sizeof what, "the initial state x0_%s = %%g is beyond its bound "
                     "%%g", hssv_fmu_state_names[i]);
            return fail(m, what, m->x[i], hssv_fmu_bound[i]);
        }
    }
    for (i = 0; i < HSSV_FMU_SZ_ARG; ++i) arg[i] = 0;
    for (i = 0; i < HSSV_FMU_SZ_RES; ++i) res[i] = 0;
    arg[0] = m->p;
    res[0] = m->pd;
    if (hssv_derive(arg, res, m->iw, m->w, 0)) return fail(m, "hssv_derive failed%.0f%.0f",
                                                          0.0, 0.0);
    for (i = 0; i < HSSV_NPD; ++i)
        if (!isfinite(m->pd[i]))
            return fail(m, "the parameters give a non-finite coefficient (pd[%.0f] = %g): "
                           "no cavity of real length and radius past the transom", i, m->pd[i]);
    if (!(m->pd[HSSV_PD_GAP] > 0.0))
        return fail(m, "the body does not fit its cavity (R >= Rc: gap %g)%.0f",
                    m->pd[HSSV_PD_GAP], 0.0);
#if HSSV_FMU_KIND == HSSV_FMU_KIND_CL
    m->step = step_for(m->p);
#else
    m->step = hssv_fmu_plant_step;
#endif
    m->k = 0;
    m->next_valid = 0;
    m->state = ST_STEP;
    return refresh_outputs(m);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((inst_t *)c)->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    inst_t *m = (inst_t *)c;
    m->state = ST_INSTANTIATED;
    set_start(m);
    return fmi2OK;
}

/* ---- getting and setting values ------------------------------------------------------ */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    inst_t *m = (inst_t *)c;
    size_t i;
    /* an input set since the outputs were computed: the outputs that depend on it (the
     * plant's servo rates) are computed again, with it */
    if (m->state == ST_STEP && !m->next_valid && refresh_outputs(m) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= HSSV_FMU_NR) return fail(m, "no Real of value reference %.0f%.0f",
                                              (double)vr[i], 0.0);
        value[i] = m->r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    inst_t *m = (inst_t *)c;
    size_t i;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= HSSV_FMU_NR || is_vr(vr[i], HSSV_FMU_VR_X, HSSV_FMU_NX)
            || is_vr(vr[i], HSSV_FMU_VR_SIG, HSSV_FMU_NSIG))
            return fail(m, "value reference %.0f is not an input or a parameter%.0f",
                        (double)vr[i], 0.0);
        if (!is_vr(vr[i], HSSV_FMU_VR_U, HSSV_FMU_NU) && m->state != ST_INSTANTIATED
            && m->state != ST_INIT)
            return fail(m, "value reference %.0f is a fixed parameter: set before "
                           "initialization%.0f", (double)vr[i], 0.0);
        if (!isfinite(value[i]))
            return fail(m, "value reference %.0f: %g is not a finite number", (double)vr[i],
                        value[i]);
        if (m->r[vr[i]] != value[i]) m->next_valid = 0;
        m->r[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail((inst_t *)c, "no Integer variables%.0f%.0f", 0.0, 0.0) : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail((inst_t *)c, "no Boolean variables%.0f%.0f", 0.0, 0.0) : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((inst_t *)c, "no String variables%.0f%.0f", 0.0, 0.0) : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail((inst_t *)c, "no Integer variables%.0f%.0f", 0.0, 0.0) : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail((inst_t *)c, "no Boolean variables%.0f%.0f", 0.0, 0.0) : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((inst_t *)c, "no String variables%.0f%.0f", 0.0, 0.0) : fmi2OK;
}

/* ---- not supported (canGetAndSetFMUstate, providesDirectionalDerivative: false) -------- */

static fmi2Status unsupported(fmi2Component c, const char *what) {
    inst_t *m = (inst_t *)c;
    if (m && m->cb.logger)
        m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Error, "logStatusError",
                     "%s is not supported by this FMU", what);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2GetFMUstate");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    (void)s;
    return unsupported(c, "fmi2SetFMUstate");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)s;
    return unsupported(c, "fmi2FreeFMUstate");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n;
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s) {
    (void)s; (void)b; (void)n;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives (inputs are held over a step)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

/* ---- co-simulation --------------------------------------------------------------------- */

/* Whole RK4 steps of dt from the grid time t0 + k dt: the communication point must be that
 * time and the step a whole number of dt (both to 1e-6 dt: FMPy's points start + n h round
 * to about 1e-16 s; anything further off is a different grid, refused rather than rounded). */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    inst_t *m = (inst_t *)c;
    double tk = m->t0 + (double)m->k * m->dt, nd;
    long n, j;
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m->state != ST_STEP) return fail(m, "fmi2DoStep out of order%.0f%.0f", 0.0, 0.0);
    if (!(fabs(currentCommunicationPoint - tk) <= 1e-6 * m->dt))
        return fail(m, "communication point %.17g s is not this FMU's time %.17g s",
                    currentCommunicationPoint, tk);
    nd = floor(communicationStepSize / m->dt + 0.5);
    if (!(nd >= 1.0) || !(fabs(nd * m->dt - communicationStepSize) <= 1e-6 * m->dt))
        return fail(m, "communication step %.17g s is not a whole number of RK4 steps of "
                       "dt = %.17g s", communicationStepSize, m->dt);
    n = (long)nd;
    for (j = 0; j < n; ++j) {
        if (!m->next_valid && one_step(m))
            return fail(m, "the generated step failed at t = %g s%.0f",
                        m->t0 + (double)m->k * m->dt, 0.0);
        m->next_valid = 0;
        m->k += 1;
        for (i = 0; i < HSSV_FMU_NX; ++i) {
            if (!(fabs(m->xn[i]) <= hssv_fmu_bound[i])) {
                char what[160];
                snprintf(what, sizeof what, "diverged at t = %%.6g s: %s = %%g left its bound",
                         hssv_fmu_state_names[i]);
                return fail(m, what, m->t0 + (double)m->k * m->dt, m->xn[i]);
            }
        }
        memcpy(m->x, m->xn, sizeof m->x);
    }
    return refresh_outputs(m);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus (fmi2DoStep is synchronous)");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    inst_t *m = (inst_t *)c;
    if (s == fmi2LastSuccessfulTime) {
        *value = m->t0 + (double)m->k * m->dt;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus of this kind");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
