/* A stand-in for BOPTEST's wrapped.fmu of singlezone_commercial_hydronic, built by the tests.
 *
 * FMI 2.0 co-simulation with exactly BOPTEST's interface (the generated variables.h lists it:
 * every input <name>_u with its Boolean <name>_activate and its applied-signal output <name>_y,
 * and every measurement) and nothing more. Physics: crude but physically sane. Two thermal
 * nodes (zone air with furniture and partitions; building mass), heated by a radiator through
 * the valve (first-order actuator, outdoor-reset supply water, pump head), an AHU with heat
 * recovery and a coil that holds the supply air setpoint, CO2 from occupants. Weather and
 * occupancy come from the FMU's own resources (weather.csv, occupancy_internalgains.csv, as
 * BOPTEST ships them); the weaSta_* outputs are the weather file's columns at the FMU's time.
 * Baseline control when nothing is overridden: PI radiator valve on BOPTEST's zone setpoint
 * schedule, PI supply fan on zone CO2, extract fan matching the supply flow. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "tables.h"
#include "variables.h"

#define K0 273.15
#define YEAR 31536000.0
#define CP_AIR 1005.0
#define RHO_AIR 1.2
#define CP_WAT 4186.0
#define C_ZON 3.0e8     /* J/K, zone air, furniture and partitions */
#define C_MAS 3.5e9     /* J/K, building mass */
#define G_ZM 6.0e4      /* W/K, zone air - mass */
#define G_ZO 3.0e3      /* W/K, zone air - outdoors (windows, walls) */
#define G_MO 7.5e2      /* W/K, mass - outdoors and ground */
#define A_SOL 150.0     /* m2, solar aperture (half to the air, half to the mass) */
#define V_ZON 27200.0   /* m3 */
#define V_INF 1.05      /* m3/s, infiltration */
#define Q_RAD 3.4e5     /* W, radiator at full flow, 55 C supply, 20 C room */
#define M_RAD 4.0       /* kg/s, radiator flow at full opening and 50 kPa */
#define Q_COI 2.5e5     /* W, coil at full flow, 55 C water, 20 C air */
#define M_COI 3.0       /* kg/s */
#define TAU_VAL 120.0   /* s, valve actuator */
#define DP_NOM 50000.0  /* Pa */
#define CO2_OUT 419.0   /* ppm */
#define CO2_GEN 1.4e-5  /* m3/s of CO2 per occupant */
#define DT_MAX 60.0     /* s, internal step */

enum { M_INST, M_INIT, M_STEP };

typedef struct {
    double r[NR];
    int b[NB];
    int mode;
    double t, Tz, Tm, yVal, iPI, iFan, co2; /* time [s], temperatures [C], states */
} Data;

typedef struct {
    fmi2CallbackFunctions cb;
    Table wea, occ;
    int cT, cH, cOcc, cCon, cRad, cWea[23];
    Data d;
} Inst;

/* weaSta_* outputs and the weather.csv columns they read (BOPTEST's names). */
static const struct { int vr; const char *col; } WEA[23] = {
    {R_weaSta_reaWeaCeiHei_y, "ceiHei"}, {R_weaSta_reaWeaCloTim_y, "cloTim"},
    {R_weaSta_reaWeaHDifHor_y, "HDifHor"}, {R_weaSta_reaWeaHDirNor_y, "HDirNor"},
    {R_weaSta_reaWeaHGloHor_y, "HGloHor"}, {R_weaSta_reaWeaHHorIR_y, "HHorIR"},
    {R_weaSta_reaWeaLat_y, "lat"}, {R_weaSta_reaWeaLon_y, "lon"},
    {R_weaSta_reaWeaNOpa_y, "nOpa"}, {R_weaSta_reaWeaNTot_y, "nTot"},
    {R_weaSta_reaWeaPAtm_y, "pAtm"}, {R_weaSta_reaWeaRelHum_y, "relHum"},
    {R_weaSta_reaWeaSolAlt_y, "solAlt"}, {R_weaSta_reaWeaSolDec_y, "solDec"},
    {R_weaSta_reaWeaSolHouAng_y, "solHouAng"}, {R_weaSta_reaWeaSolTim_y, "solTim"},
    {R_weaSta_reaWeaSolZen_y, "solZen"}, {R_weaSta_reaWeaTBlaSky_y, "TBlaSky"},
    {R_weaSta_reaWeaTDewPoi_y, "TDewPoi"}, {R_weaSta_reaWeaTDryBul_y, "TDryBul"},
    {R_weaSta_reaWeaTWetBul_y, "TWetBul"}, {R_weaSta_reaWeaWinDir_y, "winDir"},
    {R_weaSta_reaWeaWinSpe_y, "winSpe"},
};

static void say(Inst *c, fmi2Status st, const char *fmt, ...) {
    if (!c->cb.logger) return;
    char buf[600];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, "standin", st, "logStatusError", "%s", buf);
}

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }
static double ytime(double t) { double y = fmod(t, YEAR); return y < 0.0 ? y + YEAR : y; }

/* BOPTEST's zone setpoint schedule: 22 C Monday 03-19 h, Tuesday-Friday 05-19 h, else 19 C. */
static double schedule(double ty) {
    int day = (int)(ty / 86400.0) % 7;
    double h = fmod(ty, 86400.0) / 3600.0;
    return ((day == 0 && h >= 3.0 && h < 19.0) || (day >= 1 && day <= 4 && h >= 5.0 && h < 19.0))
               ? 22.0 : 19.0;
}

/* Override when activated, else the baseline value. */
static double ovr(const Data *d, int bu, int ru, double base) { return d->b[bu] ? d->r[ru] : base; }

static void substep(Inst *c, double dt) {
    Data *d = &c->d;
    double *r = d->r, ty = ytime(d->t);
    double TOut = table_value(&c->wea, c->cT, ty, 0) - K0;
    double HGlo = fmax(0.0, table_value(&c->wea, c->cH, ty, 0));
    double occ = table_value(&c->occ, c->cOcc, ty, 1);
    double gains = table_value(&c->occ, c->cCon, ty, 1) + table_value(&c->occ, c->cRad, ty, 1);
    /* radiator valve: PI on the zone temperature (conditional anti-windup), actuator lag */
    double TSet = ovr(d, B_oveTZonSet_activate, R_oveTZonSet_u, schedule(ty) + K0) - K0;
    double e = TSet - d->Tz, yUn = 0.3 * (e + d->iPI / 1800.0), yPI = clamp(yUn, 0.0, 1.0);
    if (!((yUn >= 1.0 && e > 0.0) || (yUn <= 0.0 && e < 0.0))) d->iPI += e * dt;
    double cmd = ovr(d, B_oveValRad_activate, R_oveValRad_u, yPI);
    d->yVal += (cmd - d->yVal) * (1.0 - exp(-dt / TAU_VAL));
    double dp = ovr(d, B_ovePum_activate, R_ovePum_u, DP_NOM), fp = sqrt(dp / DP_NOM);
    double TSupSet = ovr(d, B_dh_oveTSupSetHea_activate, R_dh_oveTSupSetHea_u,
                         K0 + clamp(55.0 - (TOut + 20.0) * 20.0 / 30.0, 35.0, 55.0));
    double TSup = TSupSet - K0, mRad = M_RAD * d->yVal * fp;
    double QRad = fmin(Q_RAD * d->yVal * fp * pow(fmax(0.0, TSup - d->Tz) / 35.0, 1.3),
                       mRad * CP_WAT * fmax(0.0, TSup - d->Tz));
    /* AHU: supply fan PI on zone CO2 (minimum speed 0.3), heat recovery, coil */
    double CO2Set = ovr(d, B_oveCO2ZonSet_activate, R_oveCO2ZonSet_u, 970.0);
    double eF = (d->co2 - CO2Set) / CO2Set, yFUn = 10.0 * (eF + d->iFan / 600.0);
    if (!((yFUn >= 1.0 && eF > 0.0) || (yFUn <= 0.3 && eF < 0.0))) d->iFan += eF * dt;
    double ySup = ovr(d, B_ahu_oveFanSup_activate, R_ahu_oveFanSup_u, clamp(yFUn, 0.3, 1.0));
    double VSup = fmax(0.0, 36.1 * ySup - 5.6);
    double yRet = ovr(d, B_ahu_oveFanRet_activate, R_ahu_oveFanRet_u,
                      clamp((VSup + 2.1) / 32.6, 0.0, 1.0));
    double VExt = fmax(0.0, 32.6 * yRet - 2.1), mSup = RHO_AIR * VSup;
    double mInf = RHO_AIR * (V_INF + fmax(0.0, VExt - VSup));
    double THr = d->Tz > TOut ? TOut + 0.8 * (d->Tz - TOut) : TOut;
    double TSupAirSet = ovr(d, B_oveTSupSetAir_activate, R_oveTSupSetAir_u, 20.0 + K0) - K0;
    double QCoiMax = fmin(Q_COI * fp * clamp((TSup - THr) / 35.0, 0.0, 1.0),
                          mSup * CP_AIR * fmax(0.0, TSup - THr));
    double QNeed = clamp(mSup * CP_AIR * (TSupAirSet - THr), 0.0, QCoiMax);
    double yCoi = ovr(d, B_oveValCoi_activate, R_oveValCoi_u, QCoiMax > 0.0 ? QNeed / QCoiMax : 0.0);
    double QCoi = yCoi * QCoiMax, mCoi = M_COI * yCoi * fp;
    double TSupAir = mSup > 0.0 ? THr + QCoi / (mSup * CP_AIR) : THr;
    /* two nodes, explicit Euler (dt <= 60 s is far below their time constants) */
    double Tz = d->Tz, Tm = d->Tm, Qsol = A_SOL * HGlo;
    d->Tz += dt / C_ZON * (QRad + gains + 0.5 * Qsol + G_ZO * (TOut - Tz) + G_ZM * (Tm - Tz) +
                           (mSup * CP_AIR) * (TSupAir - Tz) + mInf * CP_AIR * (TOut - Tz));
    d->Tm += dt / C_MAS * (0.5 * Qsol + G_ZM * (Tz - Tm) + G_MO * (TOut - Tm));
    double Qin = VSup + mInf / RHO_AIR;
    d->co2 = (d->co2 + dt / V_ZON * (occ * CO2_GEN * 1e6 + Qin * CO2_OUT)) / (1.0 + dt * Qin / V_ZON);
    d->t += dt;
    /* measurements and applied signals of this (last) internal step */
    double TRadRet = mRad > 0.0 ? TSup - QRad / (mRad * CP_WAT) : TSup;
    double TCoiRet = mCoi > 0.0 ? TSup - QCoi / (mCoi * CP_WAT) : TSup;
    r[R_reaTZon_y] = d->Tz + K0;
    r[R_reaQHea_y] = QRad + QCoi;
    r[R_reaCO2Zon_y] = d->co2;
    r[R_reaPPum_y] = (120.0 + 200.0 * (mRad + mCoi) / M_RAD) * dp / DP_NOM;
    r[R_reaTCoiRet_y] = TCoiRet + K0;
    r[R_dh_reaTSupHyd_y] = r[R_ahu_reaTCoiSup_y] = TSup + K0;
    r[R_dh_reaTRetHyd_y] = K0 + (mRad + mCoi > 0.0 ? (mRad * TRadRet + mCoi * TCoiRet) / (mRad + mCoi)
                                                   : TSup);
    r[R_ahu_reaFloSupAir_y] = VSup;
    r[R_ahu_reaFloExtAir_y] = VExt;
    r[R_ahu_reaPFanSup_y] = VSup > 0.0 ? 190.0 + 5.3 * pow(VSup, 2.5) : 0.0;
    r[R_ahu_reaPFanExt_y] = VExt > 0.0 ? 120.0 + 1.1 * pow(VExt, 3.0) : 0.0;
    r[R_ahu_reaTHeaRec_y] = THr + K0;
    r[R_ahu_reaTSupAir_y] = TSupAir + K0;
    r[R_ahu_reaTRetAir_y] = d->Tz + K0;
    r[R_oveValRad_y] = cmd;
    r[R_oveTZonSet_y] = TSet + K0;
    r[R_ovePum_y] = dp;
    r[R_dh_oveTSupSetHea_y] = TSupSet;
    r[R_oveCO2ZonSet_y] = CO2Set;
    r[R_ahu_oveFanSup_y] = ySup;
    r[R_ahu_oveFanRet_y] = yRet;
    r[R_oveTSupSetAir_y] = TSupAirSet + K0;
    r[R_oveValCoi_y] = yCoi;
}

static void weather_outputs(Inst *c) {
    for (int i = 0; i < 23; i++)
        c->d.r[WEA[i].vr] = table_value(&c->wea, c->cWea[i], ytime(c->d.t), 0);
}

/* ---------------------------------------------------------------------------------------
 * FMI 2.0 co-simulation API
 * ------------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[]) {
    (void)c; (void)on; (void)n; (void)k;
    return fmi2OK;
}

static int column(Inst *c, const Table *t, const char *file, const char *name, int *out) {
    *out = table_column(t, name);
    if (*out < 0) say(c, fmi2Error, "resources/%s has no column %s", file, name);
    return *out < 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)name; (void)vis; (void)log;
    Inst *c = (Inst *)calloc(1, sizeof(Inst));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    char dir[4096], path[4200], err[512];
    const char *p = res ? res : "";
    p += strncmp(p, "file://", 7) == 0 ? 7 : (strncmp(p, "file:", 5) == 0 ? 5 : 0);
    size_t k = 0;
    for (; *p && k + 1 < sizeof(dir); k++) { /* undo the URI's %XX escapes */
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            dir[k] = (char)strtol(hex, NULL, 16);
            p += 3;
        } else {
            dir[k] = *p++;
        }
    }
    dir[k] = '\0';
    int bad = type != fmi2CoSimulation || !guid || strcmp(guid, MODEL_GUID) != 0;
    if (bad) say(c, fmi2Error, "co-simulation with GUID %s only", MODEL_GUID);
    snprintf(path, sizeof(path), "%s/weather.csv", dir);
    if (!bad && (bad = table_read(&c->wea, path, NULL, 0, err, sizeof(err)) != 0)) say(c, fmi2Error, "%s", err);
    snprintf(path, sizeof(path), "%s/occupancy_internalgains.csv", dir);
    if (!bad && (bad = table_read(&c->occ, path, NULL, 0, err, sizeof(err)) != 0)) say(c, fmi2Error, "%s", err);
    const char *W = "weather.csv", *O = "occupancy_internalgains.csv";
    if (!bad) bad = column(c, &c->wea, W, "TDryBul", &c->cT) | column(c, &c->wea, W, "HGloHor", &c->cH) |
                    column(c, &c->occ, O, "Occupancy[1]", &c->cOcc) |
                    column(c, &c->occ, O, "InternalGainsCon[1]", &c->cCon) |
                    column(c, &c->occ, O, "InternalGainsRad[1]", &c->cRad);
    for (int i = 0; i < 23 && !bad; i++) bad = column(c, &c->wea, W, WEA[i].col, &c->cWea[i]);
    if (bad) {
        table_free(&c->wea);
        table_free(&c->occ);
        free(c);
        return NULL;
    }
    fmi2Reset(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    table_free(&((Inst *)c)->wea);
    table_free(&((Inst *)c)->occ);
    free(c);
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Data *d = &((Inst *)comp)->d;
    memset(d, 0, sizeof(*d));
    for (int i = 0; i < NR; i++) d->r[i] = R_START[i];
    for (int i = 0; i < NB; i++) d->b[i] = B_START[i] != 0.0;
    d->Tz = d->Tm = 20.0;
    d->co2 = CO2_OUT;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Inst *)c)->d.t = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Inst *)c)->d.mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Inst *c = (Inst *)comp;
    substep(c, 0.0); /* a step of zero length: the outputs and applied signals at the start */
    weather_outputs(c);
    c->d.mode = M_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    (void)noSet;
    Inst *c = (Inst *)comp;
    if (c->d.mode != M_STEP || !(h > 0.0) || fabs(t - c->d.t) > 1e-6 * fmax(1.0, fabs(t))) {
        say(c, fmi2Error, "doStep(%g, %g) at FMU time %g", t, h, c->d.t);
        return fmi2Error;
    }
    int n = (int)ceil(h / DT_MAX - 1e-9);
    for (int i = 0; i < n; i++) substep(c, h / n);
    c->d.t = t + h;
    weather_outputs(c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) return fmi2Error;
        v[i] = ((Inst *)c)->d.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NB) return fmi2Error;
        v[i] = ((Inst *)c)->d.b[vr[i]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst *c = (Inst *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR || R_KIND[vr[i]] != KIND_INPUT || !isfinite(v[i])) {
            say(c, fmi2Error, "cannot set value reference %u to %g", vr[i], v[i]);
            return fmi2Error;
        }
        c->d.r[vr[i]] = clamp(v[i], R_MIN[vr[i]], R_MAX[vr[i]]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NB) return fmi2Error;
        ((Inst *)c)->d.b[vr[i]] = v[i] ? 1 : 0;
    }
    return fmi2OK;
}

/* The FMU state is a copy of Data. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (!*s) *s = malloc(sizeof(Data));
    if (!*s) return fmi2Error;
    memcpy(*s, &((Inst *)c)->d, sizeof(Data));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    memcpy(&((Inst *)c)->d, s, sizeof(Data));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    free(*s);
    *s = NULL;
    return fmi2OK;
}

/* Not provided (the model description says so): */
#define NONE(decl) decl { return fmi2Error; }
NONE(fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference r[], size_t n, fmi2Integer v[]))
NONE(fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference r[], size_t n, fmi2String v[]))
NONE(fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference r[], size_t n, const fmi2Integer v[]))
NONE(fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference r[], size_t n, const fmi2String v[]))
NONE(fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n))
NONE(fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n))
NONE(fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s))
NONE(fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                             const fmi2ValueReference k[], size_t nk,
                                             const fmi2Real dk[], fmi2Real du[]))
NONE(fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference r[], size_t n,
                                            const fmi2Integer o[], const fmi2Real v[]))
NONE(fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference r[], size_t n,
                                             const fmi2Integer o[], fmi2Real v[]))
NONE(fmi2Status fmi2CancelStep(fmi2Component c))
NONE(fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v))
NONE(fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v))
NONE(fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v))
NONE(fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v))
NONE(fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v))
