/* tflm_casadi: observer step, predict-only step and output map, emitted by
 * tflm-codegen through the CasADi 3.8.2 code generator. Do not edit.
 *
 * All values are SI float32. States x = [Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt],
 * input u = slider force (N), measurements y = [Z, tip deflection] (m).
 */
#ifndef TFLM_CASADI_H
#define TFLM_CASADI_H

#define TFLM_CASADI_NX 7
#define TFLM_CASADI_NY 2
#define TFLM_CASADI_NOUT 5

#ifdef __cplusplus
extern "C" {
#endif

/* xnext = F x + G_u u + (G_y + beta dG) (y - C x): the gain schedule's weight beta
 * (0 moving .. 1 slow) blends the two gains. x[NX], y[NY] are read completely before
 * xnext[NX] is written, so xnext may be the same array as x (in-place update). */
void tflm_casadi_step(const float *x, float u, const float *y, float beta, float *xnext);

/* xnext = A_d x + B_d u: the model's time update alone (a sample without measurements).
 * x[NX] is read completely before xnext[NX] is written (in-place update allowed). */
void tflm_casadi_predict(const float *x, float u, float *xnext);

/* out = H x: slider position, slider velocity, tip deflection, deflection at each
 * configured point. x[NX] is read completely before out[NOUT] is written. */
void tflm_casadi_output(const float *x, float *out);

#ifdef __cplusplus
}
#endif

#endif /* TFLM_CASADI_H */
