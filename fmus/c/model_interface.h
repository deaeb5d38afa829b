/* What the shared FMI 2.0 wrapper (fmi2_wrapper.c) needs from one generated model.
 *
 * The generated model.c defines these tables and the CasADi functions. All functions
 * take the same arguments (t, x, u, p) so that one calling convention serves them all;
 * p holds the independent parameters first, then the calculated ones.
 *
 * Real value references index one array r[] laid out as
 *   [ x (NX) | der(x) (NX) | u (NU) | z (NZ) | p (NP) | solver_max_step ]
 * Integer and Boolean parameters live in the p block too (as doubles) and are reached
 * through their own value references (MDL_INT_P / MDL_BOOL_P).
 */
#ifndef COCRIP_MODEL_INTERFACE_H
#define COCRIP_MODEL_INTERFACE_H

typedef long long int mdl_int;
typedef int (*mdl_eval_t)(const double **arg, double **res, mdl_int *iw, double *w, int mem);
typedef int (*mdl_work_t)(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);

enum { MDL_T_REAL = 0, MDL_T_INTEGER = 1, MDL_T_BOOLEAN = 2 };

extern const char *const MDL_GUID;
extern const char *const MDL_IDENTIFIER;
extern const int MDL_NX, MDL_NU, MDL_NZ, MDL_NP, MDL_NP_IND;
extern const int MDL_N_INT, MDL_N_BOOL;
extern const double MDL_MAX_STEP_DEFAULT;

extern const double MDL_X_START[];   /* numeric starts (calculated ones: placeholder) */
extern const int MDL_X_CALC[];       /* 1: start computed from parameters (mdl_x0) */
extern const double MDL_U_START[];
extern const double MDL_P_START[];   /* independent parameters */
extern const double MDL_P_MIN[];     /* their modelDescription min/max (-/+INFINITY: none) */
extern const double MDL_P_MAX[];
extern const int MDL_P_TYPE[];       /* MDL_T_* for each of the NP parameters */
extern const int MDL_INT_P[];        /* Integer vr k -> parameter index */
extern const int MDL_BOOL_P[];       /* Boolean vr k -> parameter index */
extern const char *const MDL_NAMES[]; /* by Real-array index, for messages */

/* (t, x, u, p) -> der(x) */
int mdl_f(const double **arg, double **res, mdl_int *iw, double *w, int mem);
int mdl_f_work(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);
/* (t, x, u, p) -> z */
int mdl_g(const double **arg, double **res, mdl_int *iw, double *w, int mem);
int mdl_g_work(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);
/* (t, x, u, p) -> the nonzeros of d[der(x); z]/d[x; u], (NX+NZ) x (NX+NU), in the
 * pattern mdl_jac_sparsity_out(0) gives in CasADi's compact form: {nrow, ncol, 1} when
 * dense (column-major), else compressed columns {nrow, ncol, colind[ncol+1], row[nnz]}
 * with rows sorted within each column (sparse, so that a large model's Jacobian is as
 * much code as it has nonzeros) */
int mdl_jac(const double **arg, double **res, mdl_int *iw, double *w, int mem);
int mdl_jac_work(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);
const mdl_int *mdl_jac_sparsity_out(mdl_int i);
/* (t, x, u, p) -> calculated parameters (NP - NP_IND) */
int mdl_pcalc(const double **arg, double **res, mdl_int *iw, double *w, int mem);
int mdl_pcalc_work(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);
/* (t, x, u, p) -> start values of all states */
int mdl_x0(const double **arg, double **res, mdl_int *iw, double *w, int mem);
int mdl_x0_work(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);

/* A discrete-time model (Co-Simulation only; the wrapper built with MDL_DISCRETE defined,
 * as sources/fmi2_wrapper_discrete.c does): fmi2DoStep
 * applies the map (t, x, u, p, h) -> (x after h, z over h) in blocks of at most
 * solver_max_step, instead of integrating der(x) = mdl_f. z after a step is the last
 * block's, or the mean over the blocks where MDL_Z_MEAN is 1 (loads, forces); mdl_g
 * gives z at the present state (initialization). mdl_f and mdl_jac are unused. */
int mdl_map(const double **arg, double **res, mdl_int *iw, double *w, int mem);
int mdl_map_work(mdl_int *sz_arg, mdl_int *sz_res, mdl_int *sz_iw, mdl_int *sz_w);
extern const int MDL_Z_MEAN[];

#endif
