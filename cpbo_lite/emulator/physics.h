/* Physics of the singlezone_commercial_hydronic emulator: a lumped thermal network of the
 * building, the hydronic radiator circuit, the AHU and the baseline controllers.
 * Units: SI; temperatures in degrees Celsius inside the model, kelvin at the FMI interface. */
#ifndef CPBO_PHYSICS_H
#define CPBO_PHYSICS_H

#include "tables.h"

/* Thermal nodes (states of the implicit network). */
enum {
    N_ZON = 0,          /* zone air with furniture */
    N_WAL_INS, N_WAL_CO, N_WAL_CI,  /* external walls: insulation, concrete outer/inner half */
    N_ROO_INS, N_ROO_CO, N_ROO_CI,  /* roof */
    N_FLO_INS, N_FLO_CO, N_FLO_CI,  /* ground floor slab (to ground) */
    N_BAS_INS, N_BAS_CO, N_BAS_CI,  /* basement walls (to ground) */
    N_PAR_S, N_PAR_C,   /* internal partitions: surface layers (both faces) and core */
    N_STAR,             /* radiant star: long-wave exchange between interior surfaces */
    N_PIP,              /* distribution pipe water */
    N_RAD1,             /* radiator water + metal, N_RAD segments in flow order */
    NX = N_RAD1 + 5
};
#define N_RAD 5
#define N_SURF 5        /* interior surfaces that receive radiant and solar gains */

typedef struct {
    /* geometry and constructions */
    double C[NX];               /* heat capacities [J/K] */
    double G_out_wal, G_out_roo, G_gro_flo, G_gro_bas; /* boundary conductances [W/K] */
    double G_wal[4], G_roo[4], G_flo[4], G_bas[4]; /* ins-co, co-ci, ci-air, ci-star [W/K] */
    double G_par[3];            /* surface-air, surface-core, surface-star [W/K] */
    double G_win;               /* windows [W/K] */
    double A_win[4];            /* glazing area per facade N, S, E, W [m2] */
    double A_opa[4];            /* opaque facade area per facade [m2] */
    double A_roo;               /* roof area [m2] */
    double surf_w[N_SURF];      /* distribution of radiant and solar gains to surfaces */
    int surf_node[N_SURF];
    double Rse;                 /* outside surface resistance [m2K/W] */
    /* inputs from the parameter list (see variables.py) */
    double VZon, mInf, TGro, SHGC, shaFac, solFraAir, albedo, absOpa, lat, lon, timZon;
    double nRad, fraRadRad, UASeg, mRadNom, valAut, tauVal, UAPip, QHexMax, TPriDis;
    double epsHeaRec, VAirNom, QCoiNom, UACoi, mCoiNom, CO2Gen, CO2Out;
    double kPI, TiPI, kFan, TiFan, yFanMin, dtMax;
    int constWea;
    double dbgTOut, solSca, occSca;
    /* table columns */
    int cT, cHGlo, cHDir, cHDif, cRH, cOcc, cGCon, cGRad;
} Params;

/* Algebraic values of the last internal step, reported as outputs. */
typedef struct {
    double TOut, HGlo, HDif, HDir, relHum, solAlt, occ;
    double TSet, yVal, yCoi, mRad, mCoi, TSupWat, TRetWat, TCoiRet;
    double VSup, VExt, THeaRec, TSupAir, PFanSup, PFanExt, PPum;
    double QHea, QRad, QCoi, QPip, QLos;
    /* signals applied in place of the overridable inputs (the <name>_y outputs; TSet and yCoi
     * above are two of them): valve command, heating water and supply air setpoints [C],
     * supply and return fan speeds, zone CO2 setpoint [ppm], pump head [Pa] */
    double yValCmd, TSupSetHea, TSupSetAir, yFanSup, yFanRet, CO2Set, dpPum;
} Alg;

/* Weather-station values of BOPTEST's weaSta_* outputs not kept in Alg, SI units (K, rad). */
typedef struct {
    double TDewPoi, TWetBul, TBlaSky, pAtm, HHorIR, nTot, nOpa, ceiHei, winSpe, winDir;
    double cloTim, solTim, solHouAng, solDec, solZen, lat, lon;
} Weather;

typedef struct {
    double t;          /* time [s] */
    double x[NX];      /* node temperatures [C] */
    double yVal;       /* radiator valve position after the actuator lag [1] */
    double iPI;        /* integral of the zone temperature error [K s] */
    double iFan;       /* integral of the relative CO2 error [s] */
    double co2;        /* zone CO2 [ppm] */
    double eHea;       /* district heating energy since the start [J] */
    Alg alg;
} State;

typedef struct {
    const Table *wea;
    const Table *occ;
} Tables;

/* Columns the model reads from resources/weather.csv and resources/occupancy.csv, with their
 * physical ranges (checked when the files are read). */
#define N_WEATHER_COLUMNS 5
#define N_OCCUPANCY_COLUMNS 3
extern const ColumnSpec WEATHER_COLUMNS[N_WEATHER_COLUMNS];
extern const ColumnSpec OCCUPANCY_COLUMNS[N_OCCUPANCY_COLUMNS];

/* Derive the network from the FMU's Real and Boolean variable arrays (value-reference order
 * of variables.py; the par_* / dbg_* entries are read); returns 0 or -1 with a message. */
int physics_setup(Params *p, const double *r, const int *b, const Tables *tab, char *err,
                  size_t errlen);
/* Initial state at time t0: 20 C everywhere, outdoor CO2. r, b: as for physics_advance (the
 * overrides already activated give the applied signals at t0). */
void physics_init(State *s, const Params *p, const Tables *tab, const double *r, const int *b,
                  double t0);
/* Advance by h seconds (internal steps of at most p->dtMax). r, b: the FMU's Real and
 * Boolean arrays, of which the inputs (*_u) and their activations (*_activate) are read. */
void physics_advance(State *s, const Params *p, const Tables *tab, const double *r,
                     const int *b, double h);
/* Weather-station values at time t (the same weather and sun as the physics). */
void physics_weather(const Params *p, const Tables *tab, double t, Weather *w);

#endif
