/* Physics of the emulator. See physics.h and README.md in this folder for the model. */
#include "physics.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "variables.h"

#define CP_AIR 1005.0       /* J/(kg K) */
#define RHO_AIR 1.2         /* kg/m3 */
#define CP_WAT 4186.0       /* J/(kg K) */
#define CP_STEEL 500.0      /* J/(kg K) */
#define T_PIPE_ENV 20.0     /* C, pipe surroundings (facts) */
#define YEAR_S 31536000.0
#define DP_NOM 50000.0      /* Pa, pump head (facts) */
#define HEX_APPROACH 2.0    /* K, exchanger approach to the primary supply */
#define REG_DT 0.05         /* K, regularisation of |dT|^n near zero */
#define PI_ 3.14159265358979323846
#define CO2_SET 970.0       /* ppm, baseline zone CO2 setpoint of the supply fan (facts) */
#define T_SUP_AIR_SET 20.0  /* C, baseline AHU supply air setpoint (facts) */

/* Fans: flow against speed and electric power against flow, fitted to BOPTEST's reference
 * (days 28-35, all signals): V = a*y + b [m3/s]; P = c0 + c1*V^c2 [W] while running. */
static const double FAN_SUP_A = 36.094, FAN_SUP_B = -5.611;
static const double FAN_EXT_A = 32.616, FAN_EXT_B = -2.093;
static const double PFAN_SUP[3] = {188.49, 5.2837, 2.5};
static const double PFAN_EXT[3] = {119.13, 1.0904, 3.0};
/* Pump: P = (P0 + P1 * m / m_nom) * dp / dp_nom [W], fitted to the same reference. */
static const double PUMP_P0 = 117.69, PUMP_P1 = 201.18;

/* ---------------------------------------------------------------------------------------
 * constructions (emulator facts): layer thickness [m], conductivity, heat capacity, density
 * ------------------------------------------------------------------------------------- */
typedef struct { double d, k, c, rho; } Layer;
static const Layer INS_WAL = {0.27, 0.04, 1000.0, 50.0};
static const Layer CON_WAL = {0.20, 1.4, 840.0, 2240.0};
static const Layer INS_ROO = {0.52, 0.04, 1000.0, 50.0};
static const Layer CON_ROO = {0.27, 1.4, 840.0, 2240.0};
static const Layer INS_FLO = {0.15, 0.04, 1000.0, 50.0};
static const Layer CON_FLO = {0.20, 1.4, 840.0, 2240.0};
static const Layer PARTIT = {0.15, 0.5, 1000.0, 250.0};
/* areas [m2] (facts) */
static const double A_FAC_GROSS[4] = {377.0, 377.0, 1131.0, 1131.0}; /* N S E W */
static const double A_FAC_WIN[4] = {200.0, 200.0, 504.0, 504.0};
static const double A_ROOF = 2523.0, A_SLAB = 2523.0, A_BASE = 921.0, A_PART = 17680.0;
/* outside surface resistance [m2K/W] (ISO 6946) */
static const double RSE = 0.04;
/* heat capacity of the (massless) radiant star node, kept small but positive [J/K] */
#define C_STAR 1.0e3
/* outward normals of the facades N, S, E, W in (east, north) */
static const double FAC_NORMAL[4][2] = {{0.0, 1.0}, {0.0, -1.0}, {1.0, 0.0}, {-1.0, 0.0}};

/* Resource columns and their physical ranges. The ranges only catch a wrong unit, a
 * missing-value marker (9999) or garbage: air temperature 180-340 K (beyond the records on
 * Earth), relative humidity as a fraction, hourly irradiance up to 1500 W/m2 (above the solar
 * constant, 1361 W/m2), occupant counts and internal gains not negative. */
const ColumnSpec WEATHER_COLUMNS[N_WEATHER_COLUMNS] = {
    {"TDryBul", 180.0, 340.0, "K"},
    {"HGloHor", 0.0, 1500.0, "W/m2"},
    {"HDirNor", 0.0, 1500.0, "W/m2"},
    {"HDifHor", 0.0, 1500.0, "W/m2"},
    {"relHum", 0.0, 1.0, "(fraction)"},
};
const ColumnSpec OCCUPANCY_COLUMNS[N_OCCUPANCY_COLUMNS] = {
    {"Occupancy[1]", 0.0, 1e5, "occupants"},
    {"InternalGainsCon[1]", 0.0, 1e8, "W"},
    {"InternalGainsRad[1]", 0.0, 1e8, "W"},
};

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* Two-layer construction (insulation outside, concrete inside) with three nodes:
 * insulation centre, concrete outer half, concrete inner half. The inner node couples to the
 * zone air by convection (hc) and to the radiant star by long-wave radiation (hr). */
static void construction(double A, Layer ins, Layer con, double Rout, double hc, double hr,
                         double *Gout, double G[4], double *Cins, double *Cco, double *Cci) {
    double Ri = ins.d / ins.k, Rc = con.d / con.k;
    *Gout = A / (Rout + 0.5 * Ri);
    G[0] = A / (0.5 * Ri + 0.25 * Rc);
    G[1] = A / (0.5 * Rc);
    G[2] = A / (0.25 * Rc + 1.0 / hc);
    G[3] = A / (0.25 * Rc + 1.0 / hr);
    *Cins = A * ins.d * ins.c * ins.rho;
    *Cco = 0.5 * A * con.d * con.c * con.rho;
    *Cci = *Cco;
}

/* Radiator heat of one segment: UA * sign(dT) |dT|^n, regularised near dT = 0. */
static double phi(double d, double n) {
    return d * pow(d * d + REG_DT * REG_DT, 0.5 * (n - 1.0));
}
static double dphi(double d, double n) {
    double s = d * d + REG_DT * REG_DT;
    return pow(s, 0.5 * (n - 1.0)) + d * d * (n - 1.0) * pow(s, 0.5 * (n - 3.0));
}

/* Steady outlet temperature of one segment: m cp (Tin - T) = UA phi(T - Tr). */
static double segment_out(double Tin, double Tr, double mcp, double UA, double n) {
    double lo = Tr, hi = Tin;
    for (int i = 0; i < 80; i++) {
        double T = 0.5 * (lo + hi);
        if (mcp * (Tin - T) > UA * phi(T - Tr, n)) lo = T; else hi = T;
    }
    return 0.5 * (lo + hi);
}

/* Segment UA such that N_RAD segments in series emit QNom at 55 C in, 35 C out, 20 C room. */
static double radiator_ua(double QNom, double n, double *mNom) {
    *mNom = QNom / (CP_WAT * 20.0);
    double lo = 1e-3, hi = 1e7;
    for (int it = 0; it < 200; it++) {
        double ua = sqrt(lo * hi), T = 55.0;
        for (int i = 0; i < N_RAD; i++) T = segment_out(T, 20.0, *mNom * CP_WAT, ua, n);
        if (T > 35.0) lo = ua; else hi = ua;
    }
    return sqrt(lo * hi);
}

/* Valve in a circuit of authority a: relative flow of a linear valve at position y. */
static double valve_flow(double y, double a) {
    y = clamp(y, 0.0, 1.0);
    return y / sqrt(a + (1.0 - a) * y * y);
}

/* Return fan speed whose extract flow equals the supply flow VSup [m3/s] (the baseline: the
 * extract follows the supply). */
static double ret_fan_speed(double VSup) {
    return clamp((VSup - FAN_EXT_B) / FAN_EXT_A, 0.0, 1.0);
}

/* Weather columns read only for the weaSta_* outputs (looked up by name when they are written,
 * so that no column index of theirs lives in the FMU state). */
static const char *const WEA_EXTRA[] = {"TDewPoi", "pAtm", "HHorIR", "nTot", "nOpa", "ceiHei",
                                        "winSpe", "winDir"};
#define N_WEA_EXTRA ((int)(sizeof(WEA_EXTRA) / sizeof(WEA_EXTRA[0])))

int physics_setup(Params *p, const double *r, const int *b, const Tables *tab, char *err,
                  size_t errlen) {
    memset(p, 0, sizeof(*p));
    p->VZon = r[R_par_VZon];
    p->mInf = r[R_par_mInf];
    p->TGro = r[R_par_TGro] - 273.15;
    p->SHGC = r[R_par_SHGC];
    p->shaFac = r[R_par_shaFac];
    p->solFraAir = r[R_par_solFraAir];
    p->albedo = r[R_par_albedo];
    p->absOpa = r[R_par_absOpa];
    p->lat = r[R_par_lat] * PI_ / 180.0;
    p->lon = r[R_par_lon];
    p->timZon = r[R_par_timZon];
    p->nRad = r[R_par_nRad];
    p->fraRadRad = r[R_par_fraRadRad];
    p->valAut = r[R_par_valAut];
    p->tauVal = r[R_par_tauVal];
    p->UAPip = r[R_par_UAPip];
    p->QHexMax = r[R_par_QHexMax];
    p->TPriDis = r[R_par_TPriDis] - 273.15;
    p->epsHeaRec = r[R_par_epsHeaRec];
    p->VAirNom = r[R_par_VAirNom];
    p->QCoiNom = r[R_par_QCoiNom];
    p->CO2Gen = r[R_par_CO2Gen];
    p->CO2Out = r[R_par_CO2Out];
    p->kPI = r[R_par_kPI];
    p->TiPI = r[R_par_TiPI];
    p->kFan = r[R_par_kFan];
    p->TiFan = r[R_par_TiFan];
    p->yFanMin = r[R_par_yFanMin];
    p->dtMax = r[R_par_dtMax];
    p->constWea = b[B_dbg_constWea];
    p->dbgTOut = r[R_dbg_TDryBul] - 273.15;
    p->solSca = r[R_dbg_solSca];
    p->occSca = r[R_dbg_occSca];
    p->Rse = RSE;

    /* zone air with furniture */
    p->C[N_ZON] = p->VZon * RHO_AIR * CP_AIR * r[R_par_furFac];
    /* opaque constructions */
    double A_opa_tot = 0.0;
    for (int f = 0; f < 4; f++) {
        p->A_win[f] = A_FAC_WIN[f];
        p->A_opa[f] = A_FAC_GROSS[f] - A_FAC_WIN[f];
        A_opa_tot += p->A_opa[f];
    }
    p->A_roo = A_ROOF;
    /* interior film: convection to the air; radiation to the star. Ceilings (heat flowing
     * up into the roof slab) and floors (heat flowing down) get ISO 6946's relative ratios. */
    double hc = r[R_par_hCon], hr = r[R_par_hRad];
    construction(A_opa_tot, INS_WAL, CON_WAL, RSE, hc, hr, &p->G_out_wal, p->G_wal,
                 &p->C[N_WAL_INS], &p->C[N_WAL_CO], &p->C[N_WAL_CI]);
    construction(A_ROOF, INS_ROO, CON_ROO, RSE, hc * 2.0, hr, &p->G_out_roo, p->G_roo,
                 &p->C[N_ROO_INS], &p->C[N_ROO_CO], &p->C[N_ROO_CI]);
    construction(A_SLAB, INS_FLO, CON_FLO, 0.0, hc * 0.28, hr, &p->G_gro_flo, p->G_flo,
                 &p->C[N_FLO_INS], &p->C[N_FLO_CO], &p->C[N_FLO_CI]);
    construction(A_BASE, INS_WAL, CON_WAL, 0.0, hc, hr, &p->G_gro_bas, p->G_bas,
                 &p->C[N_BAS_INS], &p->C[N_BAS_CO], &p->C[N_BAS_CI]);
    /* partitions: both faces in the zone; each half-thickness split into surface and core */
    double Rh = 0.5 * PARTIT.d / PARTIT.k, A2 = 2.0 * A_PART;
    p->G_par[0] = A2 / (1.0 / hc + 0.25 * Rh);
    p->G_par[1] = A2 / (0.5 * Rh);
    p->G_par[2] = A2 / (1.0 / hr + 0.25 * Rh);
    p->C[N_STAR] = C_STAR;
    double Cpar = A_PART * PARTIT.d * PARTIT.c * PARTIT.rho;
    p->C[N_PAR_S] = 0.5 * Cpar;
    p->C[N_PAR_C] = 0.5 * Cpar;
    /* windows: glazing and frame in parallel */
    double A_w = 0.0;
    for (int f = 0; f < 4; f++) A_w += p->A_win[f];
    double fra = r[R_par_fraFra];
    p->G_win = A_w * ((1.0 - fra) * r[R_par_UGla] + fra * r[R_par_UFra]);
    for (int f = 0; f < 4; f++) p->A_win[f] *= (1.0 - fra); /* glazed area for the sun */
    /* interior surfaces for radiant and solar gains, area-weighted */
    const double As[N_SURF] = {A_opa_tot, A_ROOF, A_SLAB, A_BASE, A2};
    const int nodes[N_SURF] = {N_WAL_CI, N_ROO_CI, N_FLO_CI, N_BAS_CI, N_PAR_S};
    double Atot = 0.0;
    for (int i = 0; i < N_SURF; i++) Atot += As[i];
    for (int i = 0; i < N_SURF; i++) {
        p->surf_w[i] = As[i] / Atot;
        p->surf_node[i] = nodes[i];
    }
    /* pipe and radiator */
    p->C[N_PIP] = r[R_par_CPip];
    p->UASeg = radiator_ua(r[R_par_QRadNom], p->nRad, &p->mRadNom);
    double Crad = r[R_par_VWatRad] * 1000.0 * CP_WAT + r[R_par_mDryRad] * CP_STEEL;
    for (int i = 0; i < N_RAD; i++) p->C[N_RAD1 + i] = Crad / N_RAD;
    /* heating coil: nominal water 55 -> 35 C, air 12 -> 20 C at nominal air flow */
    p->mCoiNom = p->QCoiNom / (CP_WAT * 20.0);
    double dT1 = 55.0 - 20.0, dT2 = 35.0 - 12.0;
    p->UACoi = p->QCoiNom / ((dT1 - dT2) / log(dT1 / dT2));

    /* table columns, in the order of WEATHER_COLUMNS and OCCUPANCY_COLUMNS */
    int *wi[N_WEATHER_COLUMNS] = {&p->cT, &p->cHGlo, &p->cHDir, &p->cHDif, &p->cRH};
    for (int i = 0; i < N_WEATHER_COLUMNS; i++) {
        *wi[i] = table_column(tab->wea, WEATHER_COLUMNS[i].name);
        if (*wi[i] < 0) {
            snprintf(err, errlen, "weather.csv has no column %s", WEATHER_COLUMNS[i].name);
            return -1;
        }
    }
    for (int i = 0; i < N_WEA_EXTRA; i++) {
        if (table_column(tab->wea, WEA_EXTRA[i]) < 0) {
            snprintf(err, errlen, "weather.csv has no column %s", WEA_EXTRA[i]);
            return -1;
        }
    }
    int *oi[N_OCCUPANCY_COLUMNS] = {&p->cOcc, &p->cGCon, &p->cGRad};
    for (int i = 0; i < N_OCCUPANCY_COLUMNS; i++) {
        *oi[i] = table_column(tab->occ, OCCUPANCY_COLUMNS[i].name);
        if (*oi[i] < 0) {
            snprintf(err, errlen, "occupancy.csv has no column %s", OCCUPANCY_COLUMNS[i].name);
            return -1;
        }
    }
    for (int i = 0; i < NX; i++) {
        if (!(p->C[i] > 0.0) || !isfinite(p->C[i])) {
            snprintf(err, errlen, "node %d has a non-positive heat capacity", i);
            return -1;
        }
    }
    if (!(p->UASeg > 0.0) || !isfinite(p->UASeg)) {
        snprintf(err, errlen, "radiator sizing failed");
        return -1;
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------
 * boundary conditions
 * ------------------------------------------------------------------------------------- */
typedef struct {
    double TOut, HGlo, HDir, HDif, relHum, solAlt;
    double occ, gCon, gRad;
    double Qsol;            /* transmitted solar [W] */
    double TeqWal, TeqRoo;  /* sol-air temperatures [C] */
} Boundary;

static double year_time(double t) {
    double y = fmod(t, YEAR_S);
    return y < 0.0 ? y + YEAR_S : y;
}

/* Incidence angle modifier of the glazing for beam radiation (ASHRAE form, b0 = 0.2). */
static double iam(double cosi) {
    if (cosi <= 0.0) return 0.0;
    return clamp(1.0 - 0.2 * (1.0 / cosi - 1.0), 0.0, 1.0);
}

/* Solar position at ty [s of the year], local standard time (Spencer's declination and
 * equation of time): declination [rad], solar time minus clock time [s], and the sun's
 * direction cosines (up, east, north). */
typedef struct { double decl, corr, sz, se, sn; } Sun;

static Sun sun_position(const Params *p, double ty) {
    Sun s;
    double B = 2.0 * PI_ * (ty / 86400.0) / 365.0;
    double decl = 0.006918 - 0.399912 * cos(B) + 0.070257 * sin(B) - 0.006758 * cos(2 * B) +
                  0.000907 * sin(2 * B) - 0.002697 * cos(3 * B) + 0.00148 * sin(3 * B);
    double eot = 229.18 * (0.000075 + 0.001868 * cos(B) - 0.032077 * sin(B) -
                           0.014615 * cos(2 * B) - 0.04089 * sin(2 * B)); /* minutes */
    double hour = fmod(ty, 86400.0) / 3600.0 + (4.0 * (p->lon - 15.0 * p->timZon) + eot) / 60.0;
    double w = (hour - 12.0) * 15.0 * PI_ / 180.0;
    s.decl = decl;
    s.corr = 60.0 * (4.0 * (p->lon - 15.0 * p->timZon) + eot);
    s.sz = sin(p->lat) * sin(decl) + cos(p->lat) * cos(decl) * cos(w);
    s.se = -cos(decl) * sin(w);
    s.sn = cos(p->lat) * sin(decl) - sin(p->lat) * cos(decl) * cos(w);
    return s;
}

static void boundary(Boundary *bc, const Params *p, const Tables *tab, double t) {
    double ty = year_time(t);
    double tr = year_time(t + 1800.0); /* hourly radiation sums are centred on the hour */
    bc->TOut = p->constWea ? p->dbgTOut : table_value(tab->wea, p->cT, ty, 0) - 273.15;
    bc->relHum = table_value(tab->wea, p->cRH, ty, 0);
    bc->HGlo = fmax(0.0, table_value(tab->wea, p->cHGlo, tr, 0));
    bc->HDir = fmax(0.0, table_value(tab->wea, p->cHDir, tr, 0));
    bc->HDif = fmax(0.0, table_value(tab->wea, p->cHDif, tr, 0));
    bc->occ = p->occSca * fmax(0.0, table_value(tab->occ, p->cOcc, ty, 0));
    bc->gCon = p->occSca * fmax(0.0, table_value(tab->occ, p->cGCon, ty, 0));
    bc->gRad = p->occSca * fmax(0.0, table_value(tab->occ, p->cGRad, ty, 0));

    Sun sun = sun_position(p, ty);
    double sz = sun.sz, se = sun.se, sn = sun.sn;
    bc->solAlt = asin(clamp(sz, -1.0, 1.0));

    double sca = p->solSca;
    double HGlo = sca * bc->HGlo, HDir = sca * bc->HDir, HDif = sca * bc->HDif;
    if (sz <= 0.0) HDir = 0.0;
    /* vertical facades: beam + isotropic sky diffuse + ground reflection */
    double diffVert = 0.5 * HDif + 0.5 * p->albedo * HGlo;
    double Qsol = 0.0, Iopa = 0.0, Aopa = 0.0;
    for (int f = 0; f < 4; f++) {
        double cosi = FAC_NORMAL[f][0] * se + FAC_NORMAL[f][1] * sn;
        double beam = HDir * fmax(0.0, cosi);
        double If = p->shaFac * (beam + diffVert);
        /* hemispherical average of the incidence modifier for diffuse light: 0.85 */
        Qsol += p->A_win[f] * p->SHGC * p->shaFac * (beam * iam(cosi) + 0.85 * diffVert);
        Iopa += p->A_opa[f] * If;
        Aopa += p->A_opa[f];
    }
    bc->Qsol = Qsol;
    bc->TeqWal = bc->TOut + p->absOpa * p->Rse * Iopa / Aopa;
    bc->TeqRoo = bc->TOut + p->absOpa * p->Rse * HGlo;
}

/* Zone setpoint schedule (facts): 22 C Monday 03-19 h and Tuesday-Friday 05-19 h, else 19 C.
 * Day 0 is a Monday. */
static double schedule(double t) {
    double ty = year_time(t);
    long day = (long)floor(ty / 86400.0);
    int dow = (int)(day % 7);
    double h = (ty - 86400.0 * (double)day) / 3600.0;
    int on = (dow == 0 && h >= 3.0 && h < 19.0) || (dow >= 1 && dow <= 4 && h >= 5.0 && h < 19.0);
    return on ? 22.0 : 19.0;
}

/* Heating water supply setpoint from the outdoor reset curve (facts). */
static double reset_curve(double TOut) {
    double T = 55.0 + (TOut + 20.0) * (35.0 - 55.0) / 30.0;
    return clamp(T, 35.0, 55.0);
}

/* Counterflow coil: heat to the air for water flow fraction fw (of nominal). */
static double coil_heat(const Params *p, double fw, double mAir, double Tw, double Ta) {
    double Cw = fw * p->mCoiNom * CP_WAT, Ca = mAir * CP_AIR;
    if (Cw <= 0.0 || Ca <= 0.0 || Tw <= Ta) return 0.0;
    double Cmin = fmin(Cw, Ca), Cmax = fmax(Cw, Ca), Cr = Cmin / Cmax;
    double ntu = p->UACoi / Cmin, eps;
    if (fabs(1.0 - Cr) < 1e-9) eps = ntu / (1.0 + ntu);
    else {
        double e = exp(-ntu * (1.0 - Cr));
        eps = (1.0 - e) / (1.0 - Cr * e);
    }
    return eps * Cmin * (Tw - Ta);
}

/* Solve A x = rhs in place (dense, partial pivoting). */
static int solve(double A[NX][NX], double *x) {
    for (int k = 0; k < NX; k++) {
        int piv = k;
        double best = fabs(A[k][k]);
        for (int i = k + 1; i < NX; i++)
            if (fabs(A[i][k]) > best) { best = fabs(A[i][k]); piv = i; }
        if (best == 0.0) return -1;
        if (piv != k) {
            for (int j = 0; j < NX; j++) { double tmp = A[k][j]; A[k][j] = A[piv][j]; A[piv][j] = tmp; }
            double tmp = x[k]; x[k] = x[piv]; x[piv] = tmp;
        }
        for (int i = k + 1; i < NX; i++) {
            double f = A[i][k] / A[k][k];
            if (f == 0.0) continue;
            for (int j = k; j < NX; j++) A[i][j] -= f * A[k][j];
            x[i] -= f * x[k];
        }
    }
    for (int k = NX - 1; k >= 0; k--) {
        double s = x[k];
        for (int j = k + 1; j < NX; j++) s -= A[k][j] * x[j];
        x[k] = s / A[k][k];
    }
    return 0;
}

#define LINK(i, j, G)                                                                        \
    do {                                                                                     \
        double g_ = (G), q_ = g_ * (x[j] - x[i]);                                            \
        f[i] += q_; f[j] -= q_;                                                              \
        J[i][j] += g_; J[i][i] -= g_; J[j][i] += g_; J[j][j] -= g_;                           \
    } while (0)
#define BOUND(i, G, T)                                                                       \
    do {                                                                                     \
        double g_ = (G);                                                                     \
        f[i] += g_ * ((T) - x[i]); J[i][i] -= g_;                                            \
    } while (0)

static void substep(State *s, const Params *p, const Tables *tab, const double *r,
                    const int *b, double dt, double t1) {
    Boundary bc;
    boundary(&bc, p, tab, t1);
    double *x = s->x;
    double Tz = x[N_ZON];
    Alg *a = &s->alg;

    /* --- radiator valve: PI on zone air temperature, then the actuator lag ---------------- */
    double TSet = b[B_oveTZonSet_activate] ? r[R_oveTZonSet_u] - 273.15 : schedule(s->t);
    double e = TSet - Tz;
    double yUn = p->kPI * (e + s->iPI / p->TiPI);
    double yPI = clamp(yUn, 0.0, 1.0);
    if (!((yUn >= 1.0 && e > 0.0) || (yUn <= 0.0 && e < 0.0))) s->iPI += e * dt;
    double cmd = b[B_oveValRad_activate] ? clamp(r[R_oveValRad_u], 0.0, 1.0) : yPI;
    s->yVal += (cmd - s->yVal) * (1.0 - exp(-dt / p->tauVal));
    if (fabs(cmd - s->yVal) < 1e-12) s->yVal = cmd; /* arrived: no endless denormal tail */
    double dp = b[B_ovePum_activate] ? fmax(0.0, r[R_ovePum_u]) : DP_NOM;
    double fp = sqrt(dp / DP_NOM);
    double mRad = p->mRadNom * valve_flow(s->yVal, p->valAut) * fp;

    /* --- supply water: reset curve, exchanger limits ------------------------------------- */
    double TSupSet = b[B_dh_oveTSupSetHea_activate] ? r[R_dh_oveTSupSetHea_u] - 273.15
                                                    : reset_curve(bc.TOut);
    double TSupWat = fmin(TSupSet, p->TPriDis - HEX_APPROACH);
    double mPrev = a->mRad + a->mCoi;
    if (mPrev > 0.0 && mPrev * CP_WAT * (TSupWat - a->TRetWat) > p->QHexMax)
        TSupWat = a->TRetWat + p->QHexMax / (mPrev * CP_WAT);

    /* --- AHU: CO2-driven supply fan, heat recovery, coil -------------------------------- */
    double CO2Set = b[B_oveCO2ZonSet_activate] ? r[R_oveCO2ZonSet_u] : CO2_SET;
    double eF = (s->co2 - CO2Set) / CO2Set;
    double yFUn = p->kFan * (eF + s->iFan / p->TiFan);
    double yFan = clamp(yFUn, p->yFanMin, 1.0);
    if (!((yFUn >= 1.0 && eF > 0.0) || (yFUn <= p->yFanMin && eF < 0.0))) s->iFan += eF * dt;
    double ySup = b[B_ahu_oveFanSup_activate] ? clamp(r[R_ahu_oveFanSup_u], 0.0, 1.0) : yFan;
    double VSup = fmax(0.0, FAN_SUP_A * ySup + FAN_SUP_B);
    double VExt = b[B_ahu_oveFanRet_activate]
                      ? fmax(0.0, FAN_EXT_A * clamp(r[R_ahu_oveFanRet_u], 0.0, 1.0) + FAN_EXT_B)
                      : VSup;
    double mSup = RHO_AIR * VSup, mExt = RHO_AIR * VExt;
    double mInfTot = p->mInf + fmax(0.0, mExt - mSup);
    double TSupAirSet = b[B_oveTSupSetAir_activate] ? r[R_oveTSupSetAir_u] - 273.15
                                                    : T_SUP_AIR_SET;
    double eps = clamp(1.0 - (1.0 - p->epsHeaRec) * VSup / p->VAirNom, 0.0, 0.99);
    if (mSup > 0.0 && mExt < mSup) eps *= mExt / mSup;
    double THr = bc.TOut;
    if (Tz > bc.TOut && bc.TOut < TSupAirSet)
        THr = bc.TOut + fmin(eps * (Tz - bc.TOut), TSupAirSet - bc.TOut);
    double yCoi = 0.0, QCoi = 0.0;
    if (b[B_oveValCoi_activate]) {
        yCoi = clamp(r[R_oveValCoi_u], 0.0, 1.0);
        QCoi = coil_heat(p, valve_flow(yCoi, p->valAut) * fp, mSup, TSupWat, THr);
    } else if (mSup > 0.0) {
        double Qneed = mSup * CP_AIR * (TSupAirSet - THr);
        double Qfull = coil_heat(p, fp, mSup, TSupWat, THr);
        if (Qneed <= 0.0 || Qfull <= 0.0) {
            yCoi = 0.0;
        } else if (Qfull <= Qneed) {
            yCoi = 1.0;
            QCoi = Qfull;
        } else { /* ideal coil valve control: bisection on the valve position */
            double lo = 0.0, hi = 1.0;
            for (int i = 0; i < 50; i++) {
                double mid = 0.5 * (lo + hi);
                if (coil_heat(p, valve_flow(mid, p->valAut) * fp, mSup, TSupWat, THr) < Qneed)
                    lo = mid;
                else
                    hi = mid;
            }
            yCoi = 0.5 * (lo + hi);
            QCoi = Qneed;
        }
    }
    double mCoi = p->mCoiNom * valve_flow(yCoi, p->valAut) * fp;
    double TSupAir = mSup > 0.0 ? THr + QCoi / (mSup * CP_AIR) : THr;
    double TCoiRet = mCoi > 0.0 ? TSupWat - QCoi / (mCoi * CP_WAT) : TSupWat;

    /* --- thermal network: linearly implicit Euler ------------------------------------------ */
    double f[NX], J[NX][NX];
    memset(f, 0, sizeof(f));
    memset(J, 0, sizeof(J));
    BOUND(N_WAL_INS, p->G_out_wal, bc.TeqWal);
    LINK(N_WAL_INS, N_WAL_CO, p->G_wal[0]);
    LINK(N_WAL_CO, N_WAL_CI, p->G_wal[1]);
    LINK(N_WAL_CI, N_ZON, p->G_wal[2]);
    LINK(N_WAL_CI, N_STAR, p->G_wal[3]);
    BOUND(N_ROO_INS, p->G_out_roo, bc.TeqRoo);
    LINK(N_ROO_INS, N_ROO_CO, p->G_roo[0]);
    LINK(N_ROO_CO, N_ROO_CI, p->G_roo[1]);
    LINK(N_ROO_CI, N_ZON, p->G_roo[2]);
    LINK(N_ROO_CI, N_STAR, p->G_roo[3]);
    BOUND(N_FLO_INS, p->G_gro_flo, p->TGro);
    LINK(N_FLO_INS, N_FLO_CO, p->G_flo[0]);
    LINK(N_FLO_CO, N_FLO_CI, p->G_flo[1]);
    LINK(N_FLO_CI, N_ZON, p->G_flo[2]);
    LINK(N_FLO_CI, N_STAR, p->G_flo[3]);
    BOUND(N_BAS_INS, p->G_gro_bas, p->TGro);
    LINK(N_BAS_INS, N_BAS_CO, p->G_bas[0]);
    LINK(N_BAS_CO, N_BAS_CI, p->G_bas[1]);
    LINK(N_BAS_CI, N_ZON, p->G_bas[2]);
    LINK(N_BAS_CI, N_STAR, p->G_bas[3]);
    LINK(N_ZON, N_PAR_S, p->G_par[0]);
    LINK(N_PAR_S, N_PAR_C, p->G_par[1]);
    LINK(N_PAR_S, N_STAR, p->G_par[2]);
    BOUND(N_ZON, p->G_win, bc.TOut);
    BOUND(N_ZON, mInfTot * CP_AIR, bc.TOut);
    BOUND(N_ZON, mSup * CP_AIR, TSupAir);
    f[N_ZON] += bc.gCon + p->solFraAir * bc.Qsol;
    for (int k = 0; k < N_SURF; k++)
        f[p->surf_node[k]] += p->surf_w[k] * (bc.gRad + (1.0 - p->solFraAir) * bc.Qsol);
    double mc = mRad * CP_WAT;
    BOUND(N_PIP, mc, TSupWat);
    BOUND(N_PIP, p->UAPip, T_PIPE_ENV);
    double fr = p->fraRadRad;
    for (int i = 0; i < N_RAD; i++) {
        int n = N_RAD1 + i, up = i == 0 ? N_PIP : n - 1;
        f[n] += mc * (x[up] - x[n]);
        J[n][up] += mc;
        J[n][n] -= mc;
        double d = x[n] - x[N_ZON];
        double q = p->UASeg * phi(d, p->nRad), dq = p->UASeg * dphi(d, p->nRad);
        f[n] -= q;
        J[n][n] -= dq;
        J[n][N_ZON] += dq;
        f[N_ZON] += (1.0 - fr) * q;
        J[N_ZON][n] += (1.0 - fr) * dq;
        J[N_ZON][N_ZON] -= (1.0 - fr) * dq;
        for (int k = 0; k < N_SURF; k++) {
            int sk = p->surf_node[k];
            double w = fr * p->surf_w[k];
            f[sk] += w * q;
            J[sk][n] += w * dq;
            J[sk][N_ZON] -= w * dq;
        }
    }
    /* (C/dt - J) dx = f */
    for (int i = 0; i < NX; i++) {
        for (int j = 0; j < NX; j++) J[i][j] = -J[i][j];
        J[i][i] += p->C[i] / dt;
    }
    if (solve(J, f) == 0)
        for (int i = 0; i < NX; i++) x[i] += f[i];

    /* --- zone CO2: implicit Euler of the well-mixed balance ------------------------------ */
    double Qin = (mSup + mInfTot) / RHO_AIR;
    s->co2 = (s->co2 + dt / p->VZon * (bc.occ * p->CO2Gen * 1e6 + Qin * p->CO2Out)) /
             (1.0 + dt * Qin / p->VZon);

    /* --- algebraic values at the new state ------------------------------------------------ */
    Tz = x[N_ZON];
    double QRad = 0.0;
    for (int i = 0; i < N_RAD; i++) QRad += p->UASeg * phi(x[N_RAD1 + i] - Tz, p->nRad);
    double TRadOut = x[N_RAD1 + N_RAD - 1];
    double mTot = mRad + mCoi;
    a->TOut = bc.TOut;
    a->HGlo = bc.HGlo;
    a->HDif = bc.HDif;
    a->HDir = bc.HDir;
    a->relHum = bc.relHum;
    a->solAlt = bc.solAlt;
    a->occ = bc.occ;
    a->TSet = TSet;
    a->yVal = s->yVal;
    a->yCoi = yCoi;
    a->yValCmd = cmd;
    a->TSupSetHea = TSupSet;
    a->TSupSetAir = TSupAirSet;
    a->yFanSup = ySup;
    a->yFanRet = b[B_ahu_oveFanRet_activate] ? clamp(r[R_ahu_oveFanRet_u], 0.0, 1.0)
                                             : ret_fan_speed(VSup);
    a->CO2Set = CO2Set;
    a->dpPum = dp;
    a->mRad = mRad;
    a->mCoi = mCoi;
    a->TSupWat = TSupWat;
    a->TRetWat = mTot > 0.0 ? (mRad * TRadOut + mCoi * TCoiRet) / mTot : TRadOut;
    a->TCoiRet = TCoiRet;
    a->VSup = VSup;
    a->VExt = VExt;
    a->THeaRec = THr;
    a->TSupAir = TSupAir;
    a->PFanSup = VSup > 0.0 ? PFAN_SUP[0] + PFAN_SUP[1] * pow(VSup, PFAN_SUP[2]) : 0.0;
    a->PFanExt = VExt > 0.0 ? PFAN_EXT[0] + PFAN_EXT[1] * pow(VExt, PFAN_EXT[2]) : 0.0;
    a->PPum = dp > 0.0 ? (PUMP_P0 + PUMP_P1 * mTot / p->mRadNom) * dp / DP_NOM : 0.0;
    a->QRad = QRad;
    a->QCoi = QCoi;
    a->QPip = p->UAPip * (x[N_PIP] - T_PIPE_ENV);
    a->QHea = mc * (TSupWat - TRadOut) + QCoi;
    a->QLos = p->G_out_wal * (x[N_WAL_INS] - bc.TeqWal) + p->G_out_roo * (x[N_ROO_INS] - bc.TeqRoo) +
              p->G_gro_flo * (x[N_FLO_INS] - p->TGro) + p->G_gro_bas * (x[N_BAS_INS] - p->TGro) +
              (p->G_win + mInfTot * CP_AIR) * (Tz - bc.TOut) + mSup * CP_AIR * (Tz - THr) +
              a->QPip - bc.Qsol - bc.gCon - bc.gRad;
    s->eHea += dt * a->QHea;
    s->t = t1;
}

void physics_init(State *s, const Params *p, const Tables *tab, const double *r, const int *b,
                  double t0) {
    memset(s, 0, sizeof(*s));
    s->t = t0;
    for (int i = 0; i < NX; i++) s->x[i] = 20.0;
    s->co2 = p->CO2Out;
    s->alg.TRetWat = 20.0;
    /* algebraic values at t0 with closed valves: a zero-length evaluation */
    Boundary bc;
    boundary(&bc, p, tab, t0);
    Alg *a = &s->alg;
    a->TOut = bc.TOut;
    a->HGlo = bc.HGlo;
    a->HDif = bc.HDif;
    a->HDir = bc.HDir;
    a->relHum = bc.relHum;
    a->solAlt = bc.solAlt;
    a->occ = bc.occ;
    a->TSupWat = 20.0;
    a->TCoiRet = 20.0;
    a->THeaRec = 20.0;
    a->TSupAir = 20.0;
    /* signals applied at t0: the overrides, else the baseline controllers at the initial state
     * with empty integrators (the radiator valve itself starts closed, the coil valve and the
     * fans' air flows at zero) */
    a->TSet = b[B_oveTZonSet_activate] ? r[R_oveTZonSet_u] - 273.15 : schedule(t0);
    a->yValCmd = b[B_oveValRad_activate] ? clamp(r[R_oveValRad_u], 0.0, 1.0)
                                         : clamp(p->kPI * (a->TSet - s->x[N_ZON]), 0.0, 1.0);
    a->yCoi = b[B_oveValCoi_activate] ? clamp(r[R_oveValCoi_u], 0.0, 1.0) : 0.0;
    a->TSupSetHea = b[B_dh_oveTSupSetHea_activate] ? r[R_dh_oveTSupSetHea_u] - 273.15
                                                   : reset_curve(bc.TOut);
    a->TSupSetAir = b[B_oveTSupSetAir_activate] ? r[R_oveTSupSetAir_u] - 273.15 : T_SUP_AIR_SET;
    a->CO2Set = b[B_oveCO2ZonSet_activate] ? r[R_oveCO2ZonSet_u] : CO2_SET;
    a->yFanSup = b[B_ahu_oveFanSup_activate]
                     ? clamp(r[R_ahu_oveFanSup_u], 0.0, 1.0)
                     : clamp(p->kFan * (s->co2 - a->CO2Set) / a->CO2Set, p->yFanMin, 1.0);
    a->yFanRet = b[B_ahu_oveFanRet_activate]
                     ? clamp(r[R_ahu_oveFanRet_u], 0.0, 1.0)
                     : ret_fan_speed(fmax(0.0, FAN_SUP_A * a->yFanSup + FAN_SUP_B));
    a->dpPum = b[B_ovePum_activate] ? fmax(0.0, r[R_ovePum_u]) : DP_NOM;
}

/* Wet bulb temperature [C] at dry bulb T [C], relative humidity phi [1] and pressure pa [Pa]:
 * the psychrometric equation over water (ASHRAE Fundamentals), solved by bisection. */
static double p_sat(double T) { return 611.657 * exp(17.2799 - 4102.99 / (T + 273.15 - 35.719)); }

static double wet_bulb(double T, double phi, double pa) {
    double pw = clamp(phi, 0.0, 1.0) * p_sat(T);
    double W = 0.621945 * pw / fmax(pa - pw, 1.0);
    double lo = T - 60.0, hi = T;
    for (int i = 0; i < 60; i++) {
        double tw = 0.5 * (lo + hi), ps = p_sat(tw);
        double Ws = 0.621945 * ps / fmax(pa - ps, 1.0);
        double Wt = ((2501.0 - 2.326 * tw) * Ws - 1.006 * (T - tw)) /
                    (2501.0 + 1.86 * T - 4.186 * tw);
        if (Wt > W) hi = tw; else lo = tw;
    }
    return 0.5 * (lo + hi);
}

void physics_weather(const Params *p, const Tables *tab, double t, Weather *w) {
    const Table *wt = tab->wea;
    double ty = year_time(t);
    double TOut = p->constWea ? p->dbgTOut : table_value(wt, p->cT, ty, 0) - 273.15;
    w->TDewPoi = table_value(wt, table_column(wt, "TDewPoi"), ty, 0);
    w->pAtm = table_value(wt, table_column(wt, "pAtm"), ty, 0);
    w->HHorIR = table_value(wt, table_column(wt, "HHorIR"), ty, 0);
    w->nTot = table_value(wt, table_column(wt, "nTot"), ty, 0);
    w->nOpa = table_value(wt, table_column(wt, "nOpa"), ty, 0);
    w->ceiHei = table_value(wt, table_column(wt, "ceiHei"), ty, 0);
    w->winSpe = table_value(wt, table_column(wt, "winSpe"), ty, 0);
    w->winDir = table_value(wt, table_column(wt, "winDir"), ty, 0);
    double relHum = table_value(wt, p->cRH, ty, 0);
    w->TWetBul = wet_bulb(TOut, relHum, w->pAtm) + 273.15;
    /* sky emissivity from dew point and opaque sky cover in tenths (Clark and Allen, with
     * Walton's cloud correction, as the Modelica Buildings weather reader) */
    double n = 10.0 * clamp(w->nOpa, 0.0, 1.0);
    double eps = (0.787 + 0.764 * log(fmax(w->TDewPoi, 1.0) / 273.15)) *
                 (1.0 + 0.0224 * n - 0.0035 * n * n + 0.00028 * n * n * n);
    w->TBlaSky = (TOut + 273.15) * pow(fmax(eps, 0.0), 0.25);
    Sun sun = sun_position(p, ty);
    w->cloTim = ty;
    w->solTim = ty + sun.corr;
    w->solHouAng = 2.0 * PI_ * w->solTim / 86400.0 - PI_;
    w->solDec = sun.decl;
    w->solZen = 0.5 * PI_ - asin(clamp(sun.sz, -1.0, 1.0));
    w->lat = p->lat;
    w->lon = p->lon * PI_ / 180.0;
}

void physics_advance(State *s, const Params *p, const Tables *tab, const double *r,
                     const int *b, double h) {
    double t0 = s->t;
    long n = (long)ceil(h / p->dtMax - 1e-9);
    if (n < 1) n = 1;
    double dt = h / (double)n;
    for (long k = 1; k <= n; k++) substep(s, p, tab, r, b, dt, t0 + h * (double)k / (double)n);
    s->t = t0 + h;
}
