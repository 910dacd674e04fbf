/* FMI 2.0 co-simulation interface of the emulator. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "physics.h"
#include "state.h"
#include "variables.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    int loggingOn;
    Table wea, occ;
    Tables tabs;
    Saved d; /* everything that fmi2GetFMUstate copies */
} Instance;

static void logmsg(Instance *c, fmi2Status st, const char *cat, const char *fmt, ...) {
    if (!c || !c->cb.logger) return;
    if (st == fmi2OK && !c->loggingOn) return;
    char buf[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, st, cat, "%s", buf);
}

static void defaults(Instance *c) {
    memset(&c->d, 0, sizeof(c->d));
    c->d.magic = STATE_MAGIC;
    c->d.nr = NR;
    c->d.nb = NB;
    for (int i = 0; i < NR; i++) c->d.r[i] = R_START[i];
    for (int i = 0; i < NB; i++) c->d.b[i] = B_START[i] != 0.0;
    c->d.mode = MODE_INSTANTIATED;
}

/* file:///a/b%20c/resources -> /a/b c/resources */
static int uri_to_path(const char *uri, char *out, size_t n) {
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    size_t k = 0;
    while (*p && k + 1 < n) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            out[k++] = (char)strtol(hex, NULL, 16);
            p += 3;
        } else {
            out[k++] = *p++;
        }
    }
    out[k] = '\0';
    return *p ? -1 : 0;
}

static void write_outputs(Instance *c) {
    const Alg *a = &c->d.s.alg;
    double *r = c->d.r;
    const double K = 273.15;
    r[R_reaTZon_y] = c->d.s.x[N_ZON] + K;
    r[R_reaQHea_y] = a->QHea;
    r[R_reaPPum_y] = a->PPum;
    r[R_reaCO2Zon_y] = c->d.s.co2;
    r[R_ahu_reaTSupAir_y] = a->TSupAir + K;
    r[R_ahu_reaTRetAir_y] = c->d.s.x[N_ZON] + K;
    r[R_ahu_reaTHeaRec_y] = a->THeaRec + K;
    r[R_ahu_reaTCoiSup_y] = a->TSupWat + K;
    r[R_reaTCoiRet_y] = a->TCoiRet + K;
    r[R_ahu_reaFloSupAir_y] = a->VSup;
    r[R_ahu_reaFloExtAir_y] = a->VExt;
    r[R_ahu_reaPFanSup_y] = a->PFanSup;
    r[R_ahu_reaPFanExt_y] = a->PFanExt;
    r[R_dh_reaTSupHyd_y] = a->TSupWat + K;
    r[R_dh_reaTRetHyd_y] = a->TRetWat + K;
    r[R_weaSta_reaWeaTDryBul_y] = a->TOut + K;
    r[R_weaSta_reaWeaHGloHor_y] = a->HGlo;
    r[R_weaSta_reaWeaHDifHor_y] = a->HDif;
    r[R_weaSta_reaWeaHDirNor_y] = a->HDir;
    r[R_weaSta_reaWeaRelHum_y] = a->relHum;
    r[R_weaSta_reaWeaSolAlt_y] = a->solAlt;
    r[R_reaValRad_y] = a->yVal;
    r[R_reaValCoi_y] = a->yCoi;
    r[R_reaTZonSet_y] = a->TSet + K;
    r[R_reaQRad_y] = a->QRad;
    r[R_reaQCoi_y] = a->QCoi;
    r[R_reaQPip_y] = a->QPip;
    r[R_reaEHea_y] = c->d.s.eHea;
    r[R_reaOcc_y] = a->occ;
    r[R_dbg_QLos_y] = a->QLos;
    /* the signals applied in place of the overridable inputs */
    r[R_oveValRad_y] = a->yValCmd;
    r[R_oveTZonSet_y] = a->TSet + K;
    r[R_oveTSupSetAir_y] = a->TSupSetAir + K;
    r[R_dh_oveTSupSetHea_y] = a->TSupSetHea + K;
    r[R_ahu_oveFanSup_y] = a->yFanSup;
    r[R_ahu_oveFanRet_y] = a->yFanRet;
    r[R_oveCO2ZonSet_y] = a->CO2Set;
    r[R_ovePum_y] = a->dpPum;
    r[R_oveValCoi_y] = a->yCoi;
    /* the rest of the weather station, at the FMU's time */
    Weather w;
    physics_weather(&c->d.p, &c->tabs, c->d.s.t, &w);
    r[R_weaSta_reaWeaTDewPoi_y] = w.TDewPoi;
    r[R_weaSta_reaWeaTWetBul_y] = w.TWetBul;
    r[R_weaSta_reaWeaTBlaSky_y] = w.TBlaSky;
    r[R_weaSta_reaWeaPAtm_y] = w.pAtm;
    r[R_weaSta_reaWeaHHorIR_y] = w.HHorIR;
    r[R_weaSta_reaWeaNTot_y] = w.nTot;
    r[R_weaSta_reaWeaNOpa_y] = w.nOpa;
    r[R_weaSta_reaWeaCeiHei_y] = w.ceiHei;
    r[R_weaSta_reaWeaWinSpe_y] = w.winSpe;
    r[R_weaSta_reaWeaWinDir_y] = w.winDir;
    r[R_weaSta_reaWeaCloTim_y] = w.cloTim;
    r[R_weaSta_reaWeaSolTim_y] = w.solTim;
    r[R_weaSta_reaWeaSolHouAng_y] = w.solHouAng;
    r[R_weaSta_reaWeaSolDec_y] = w.solDec;
    r[R_weaSta_reaWeaSolZen_y] = w.solZen;
    r[R_weaSta_reaWeaLat_y] = w.lat;
    r[R_weaSta_reaWeaLon_y] = w.lon;
}

/* ---------------------------------------------------------------------------------------
 * inquiry, logging
 * ------------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->loggingOn = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------
 * creation and destruction
 * ------------------------------------------------------------------------------------- */
fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)visible;
    Instance tmp;
    memset(&tmp, 0, sizeof(tmp));
    if (functions) tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "cpbo");
    if (fmuType != fmi2CoSimulation) {
        logmsg(&tmp, fmi2Error, "logStatusError", "only co-simulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        logmsg(&tmp, fmi2Error, "logStatusError", "GUID mismatch: got %s, expected %s",
               fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    if (!fmuResourceLocation) {
        logmsg(&tmp, fmi2Error, "logStatusError", "no resource location given");
        return NULL;
    }
    char dir[4096], path[4200], err[8192];
    if (uri_to_path(fmuResourceLocation, dir, sizeof(dir)) != 0) {
        logmsg(&tmp, fmi2Error, "logStatusError", "resource location too long");
        return NULL;
    }
    size_t L = strlen(dir);
    while (L > 1 && dir[L - 1] == '/') dir[--L] = '\0';
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = tmp.cb;
    c->name = strdup(tmp.name);
    c->loggingOn = loggingOn ? 1 : 0;
    snprintf(path, sizeof(path), "%s/weather.csv", dir);
    if (table_read(&c->wea, path, WEATHER_COLUMNS, N_WEATHER_COLUMNS, err, sizeof(err)) != 0) {
        logmsg(c, fmi2Error, "logStatusError", "%s", err);
        free(c->name);
        free(c);
        return NULL;
    }
    snprintf(path, sizeof(path), "%s/occupancy.csv", dir);
    if (table_read(&c->occ, path, OCCUPANCY_COLUMNS, N_OCCUPANCY_COLUMNS, err, sizeof(err)) !=
        0) {
        logmsg(c, fmi2Error, "logStatusError", "%s", err);
        table_free(&c->wea);
        free(c->name);
        free(c);
        return NULL;
    }
    c->tabs.wea = &c->wea;
    c->tabs.occ = &c->occ;
    defaults(c);
    logmsg(c, fmi2OK, "logEvents", "instantiated with resources in %s", dir);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return;
    table_free(&c->wea);
    table_free(&c->occ);
    free(c->name);
    free(c);
}

/* ---------------------------------------------------------------------------------------
 * initialisation
 * ------------------------------------------------------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->d.mode != MODE_INSTANTIATED) {
        logmsg(c, fmi2Error, "logStatusError", "fmi2SetupExperiment only after instantiation");
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        logmsg(c, fmi2Error, "logStatusError", "startTime must be finite");
        return fmi2Error;
    }
    c->d.startTime = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->d.mode != MODE_INSTANTIATED) {
        logmsg(c, fmi2Error, "logStatusError", "fmi2EnterInitializationMode in wrong state");
        return fmi2Error;
    }
    c->d.mode = MODE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->d.mode != MODE_INIT) {
        logmsg(c, fmi2Error, "logStatusError", "fmi2ExitInitializationMode in wrong state");
        return fmi2Error;
    }
    char err[512];
    if (physics_setup(&c->d.p, c->d.r, c->d.b, &c->tabs, err, sizeof(err)) != 0) {
        logmsg(c, fmi2Error, "logStatusError", "%s", err);
        c->d.mode = MODE_ERROR;
        return fmi2Error;
    }
    physics_init(&c->d.s, &c->d.p, &c->tabs, c->d.r, c->d.b, c->d.startTime);
    write_outputs(c);
    c->d.mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->d.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    defaults(c);
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------
 * getters and setters
 * ------------------------------------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    if (!c || (nvr > 0 && (!vr || !value))) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= NR) {
            logmsg(c, fmi2Error, "logStatusError", "no Real with value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = c->d.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    if (!c || (nvr > 0 && (!vr || !value))) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= NB) {
            logmsg(c, fmi2Error, "logStatusError", "no Boolean with value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = c->d.b[vr[i]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    (void)vr;
    (void)value;
    Instance *c = (Instance *)comp;
    if (nvr == 0) return fmi2OK;
    logmsg(c, fmi2Error, "logStatusError", "the model has no Integer variables");
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    Instance *c = (Instance *)comp;
    if (nvr == 0) return fmi2OK;
    logmsg(c, fmi2Error, "logStatusError", "the model has no String variables");
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    if (!c || (nvr > 0 && (!vr || !value))) return fmi2Error;
    fmi2Status st = fmi2OK;
    for (size_t i = 0; i < nvr; i++) {
        unsigned k = vr[i];
        if (k >= NR) {
            logmsg(c, fmi2Error, "logStatusError", "no Real with value reference %u", k);
            return fmi2Error;
        }
        if (R_KIND[k] == KIND_OUTPUT) {
            logmsg(c, fmi2Error, "logStatusError", "%s is an output and cannot be set", R_NAME[k]);
            return fmi2Error;
        }
        if (R_KIND[k] == KIND_PARAMETER && c->d.mode != MODE_INSTANTIATED &&
            c->d.mode != MODE_INIT) {
            logmsg(c, fmi2Error, "logStatusError",
                   "parameter %s can only be set before initialisation ends", R_NAME[k]);
            return fmi2Error;
        }
        double v = value[i];
        if (!isfinite(v)) {
            logmsg(c, fmi2Error, "logStatusError", "%s = %g rejected: not a finite number",
                   R_NAME[k], v);
            return fmi2Error;
        }
        if (v < R_MIN[k] || v > R_MAX[k]) {
            double cl = v < R_MIN[k] ? R_MIN[k] : R_MAX[k];
            logmsg(c, fmi2Warning, "logStatusWarning",
                   "%s = %g outside [%g, %g]: clamped to %g", R_NAME[k], v, R_MIN[k], R_MAX[k], cl);
            v = cl;
            st = fmi2Warning;
        }
        c->d.r[k] = v;
    }
    return st;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    if (!c || (nvr > 0 && (!vr || !value))) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        unsigned k = vr[i];
        if (k >= NB) {
            logmsg(c, fmi2Error, "logStatusError", "no Boolean with value reference %u", k);
            return fmi2Error;
        }
        if (B_KIND[k] == KIND_PARAMETER && c->d.mode != MODE_INSTANTIATED &&
            c->d.mode != MODE_INIT) {
            logmsg(c, fmi2Error, "logStatusError",
                   "parameter %s can only be set before initialisation ends", B_NAME[k]);
            return fmi2Error;
        }
        c->d.b[k] = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    Instance *c = (Instance *)comp;
    if (nvr == 0) return fmi2OK;
    logmsg(c, fmi2Error, "logStatusError", "the model has no Integer variables");
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    Instance *c = (Instance *)comp;
    if (nvr == 0) return fmi2OK;
    logmsg(c, fmi2Error, "logStatusError", "the model has no String variables");
    return fmi2Error;
}

/* ---------------------------------------------------------------------------------------
 * FMU state
 * ------------------------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    Saved *sv = (Saved *)(*state);
    if (!sv) sv = (Saved *)malloc(sizeof(Saved));
    if (!sv) return fmi2Error;
    memcpy(sv, &c->d, sizeof(Saved));
    *state = sv;
    return fmi2OK;
}

static fmi2Status restore(Instance *c, const Saved *sv) {
    if (sv->magic != STATE_MAGIC || sv->nr != NR || sv->nb != NB) {
        logmsg(c, fmi2Error, "logStatusError", "not a state of this FMU");
        return fmi2Error;
    }
    memcpy(&c->d, sv, sizeof(Saved));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = (Instance *)comp;
    if (!c || !state) return fmi2Error;
    return restore(c, (const Saved *)state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    (void)comp;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    (void)comp;
    (void)state;
    if (!size) return fmi2Error;
    *size = SERIALIZED_STATE_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    Instance *c = (Instance *)comp;
    if (!state || !bytes || size < SERIALIZED_STATE_SIZE) {
        logmsg(c, fmi2Error, "logStatusError", "serialisation buffer too small");
        return fmi2Error;
    }
    uint64_t sum = state_checksum(state, sizeof(Saved));
    memcpy(bytes, state, sizeof(Saved));
    memcpy(bytes + sizeof(Saved), &sum, sizeof(sum));
    return fmi2OK;
}

/* Physical bounds of a restored state: node temperatures above absolute zero and below
 * 1000 C, zone CO2 in [0, 1e6] ppm. */
#define STATE_T_MIN_C (-273.15)
#define STATE_T_MAX_C 1000.0
#define STATE_CO2_MAX 1e6
/* check_saved reads the algebraic values as an array: Alg must hold doubles only */
typedef char alg_holds_doubles_only[sizeof(Alg) % sizeof(double) == 0 ? 1 : -1];

/* Everything a deserialised state restores, checked against what this instance can produce:
 * 0, or -1 with the reason in err. Values this FMU clamps or rejects when they are set
 * (inputs, parameters) must lie in their declared ranges; in step mode the derived network
 * (Params: column indices, capacities, conductances, ...) must be exactly what the
 * parameters give with this instance's tables, and the dynamic state must be finite and
 * physical. Outside step mode nothing reads Params or State before fmi2ExitInitializationMode
 * recomputes them. */
static int check_saved(const Instance *c, const Saved *sv, char *err, size_t n) {
    if (sv->mode < MODE_INSTANTIATED || sv->mode > MODE_ERROR) {
        snprintf(err, n, "unknown mode %d", sv->mode);
        return -1;
    }
    for (int i = 0; i < NR; i++) {
        double v = sv->r[i];
        if (!isfinite(v) || (R_KIND[i] != KIND_OUTPUT && (v < R_MIN[i] || v > R_MAX[i]))) {
            snprintf(err, n, "%s = %g is not in [%g, %g]", R_NAME[i], v, R_MIN[i], R_MAX[i]);
            return -1;
        }
    }
    for (int i = 0; i < NB; i++) {
        if (sv->b[i] != 0 && sv->b[i] != 1) {
            snprintf(err, n, "Boolean %s holds %d, neither 0 nor 1", B_NAME[i], sv->b[i]);
            return -1;
        }
    }
    if (!isfinite(sv->startTime)) {
        snprintf(err, n, "start time %g is not finite", sv->startTime);
        return -1;
    }
    if (sv->mode != MODE_STEP) return 0;
    const State *s = &sv->s;
    if (!isfinite(s->t)) {
        snprintf(err, n, "time %g is not finite", s->t);
        return -1;
    }
    for (int i = 0; i < NX; i++) {
        if (!(s->x[i] > STATE_T_MIN_C && s->x[i] < STATE_T_MAX_C)) {
            snprintf(err, n, "temperature of node %d, %g C, is not in (%g, %g) C", i, s->x[i],
                     STATE_T_MIN_C, STATE_T_MAX_C);
            return -1;
        }
    }
    if (!(s->yVal >= 0.0 && s->yVal <= 1.0) || !(s->co2 >= 0.0 && s->co2 <= STATE_CO2_MAX) ||
        !isfinite(s->iPI) || !isfinite(s->iFan) || !isfinite(s->eHea)) {
        snprintf(err, n, "valve %g, CO2 %g ppm or an integral (%g, %g, %g) out of range",
                 s->yVal, s->co2, s->iPI, s->iFan, s->eHea);
        return -1;
    }
    const double *alg = (const double *)&s->alg; /* Alg holds doubles only */
    for (size_t i = 0; i < sizeof(Alg) / sizeof(double); i++) {
        if (!isfinite(alg[i])) {
            snprintf(err, n, "algebraic value %zu is not finite", i);
            return -1;
        }
    }
    if (!(s->alg.mRad >= 0.0 && s->alg.mCoi >= 0.0)) {
        snprintf(err, n, "negative water flow (%g, %g kg/s)", s->alg.mRad, s->alg.mCoi);
        return -1;
    }
    Params p;
    char why[512];
    if (physics_setup(&p, sv->r, sv->b, &c->tabs, why, sizeof(why)) != 0) {
        snprintf(err, n, "its parameters do not set up: %s", why);
        return -1;
    }
    /* physics_setup zeroes p before filling it, as it did for the saved copy */
    if (memcmp(&p, &sv->p, sizeof(Params)) != 0) {
        snprintf(err, n, "its derived network (table columns, capacities, conductances) is "
                 "not what its parameters give with this instance's resources");
        return -1;
    }
    return 0;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (!c || !bytes || !state) return fmi2Error;
    if (size != SERIALIZED_STATE_SIZE) {
        logmsg(c, fmi2Error, "logStatusError", "serialised state has %zu bytes, expected %zu",
               size, (size_t)SERIALIZED_STATE_SIZE);
        return fmi2Error;
    }
    Saved tmp;
    uint64_t sum;
    memcpy(&tmp, bytes, sizeof(Saved));
    memcpy(&sum, bytes + sizeof(Saved), sizeof(sum));
    if (tmp.magic != STATE_MAGIC || tmp.nr != NR || tmp.nb != NB) {
        logmsg(c, fmi2Error, "logStatusError", "not a serialised state of this FMU");
        return fmi2Error;
    }
    if (sum != state_checksum(&tmp, sizeof(Saved))) {
        logmsg(c, fmi2Error, "logStatusError",
               "serialised state refused: its checksum does not match (corrupted, or written "
               "by another build of this FMU)");
        return fmi2Error;
    }
    char err[1024];
    if (check_saved(c, &tmp, err, sizeof(err)) != 0) {
        logmsg(c, fmi2Error, "logStatusError", "serialised state refused: %s", err);
        return fmi2Error;
    }
    Saved *sv = (Saved *)(*state);
    if (!sv) sv = (Saved *)malloc(sizeof(Saved));
    if (!sv) return fmi2Error;
    memcpy(sv, &tmp, sizeof(Saved));
    *state = sv;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    logmsg((Instance *)comp, fmi2Error, "logStatusError", "directional derivatives not provided");
    return fmi2Error;
}

/* ---------------------------------------------------------------------------------------
 * co-simulation
 * ------------------------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    logmsg((Instance *)comp, fmi2Error, "logStatusError", "input derivatives not supported");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    logmsg((Instance *)comp, fmi2Error, "logStatusError", "output derivatives not supported");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->d.mode != MODE_STEP) {
        logmsg(c, fmi2Error, "logStatusError", "fmi2DoStep before initialisation ended");
        return fmi2Error;
    }
    double h = communicationStepSize, t = c->d.s.t;
    if (!isfinite(h) || h <= 0.0) {
        logmsg(c, fmi2Error, "logStatusError", "communication step %g must be > 0", h);
        return fmi2Error;
    }
    if (!isfinite(currentCommunicationPoint) ||
        fabs(currentCommunicationPoint - t) > 1e-6 * fmax(1.0, fabs(t))) {
        logmsg(c, fmi2Error, "logStatusError",
               "communication point %.9g differs from the FMU time %.9g", currentCommunicationPoint,
               t);
        return fmi2Error;
    }
    physics_advance(&c->d.s, &c->d.p, &c->tabs, c->d.r, c->d.b, h);
    c->d.s.t = currentCommunicationPoint + h;
    for (int i = 0; i < NX; i++) {
        if (!isfinite(c->d.s.x[i])) {
            logmsg(c, fmi2Error, "logStatusError", "state %d became non-finite at t = %g", i,
                   c->d.s.t);
            c->d.mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    write_outputs(c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    logmsg((Instance *)comp, fmi2Error, "logStatusError", "steps are never asynchronous");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)comp;
    (void)s;
    if (value) *value = fmi2OK;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    if (c && value && s == fmi2LastSuccessfulTime) {
        *value = c->d.s.t;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)comp;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Boolean *value) {
    (void)comp;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)comp;
    (void)s;
    (void)value;
    return fmi2Discard;
}
