/* MuJoCo's calls timed from C (no Python in between), for the native column of
 * bench_dynamics.py: the same stage sequences as its Python MuJoCo column.
 * Usage: mujoco_calls MODEL.xml q0..q6 qd0..qd6 qdd0..qdd6 tau0..tau6
 * Prints "name best_us" per line (best of 31 batches of about 5 ms). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <mujoco/mujoco.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static const mjModel* M;
static mjData* D;
static double q[64], qd[64], qdd[64], tau[64], out[64 * 64], jacp[3 * 64], jacr[3 * 64];
static volatile double sink;

static void set_state(int acc) {
  memcpy(D->qpos, q, sizeof(double) * M->nq);
  memcpy(D->qvel, qd, sizeof(double) * M->nv);
  if (acc) memcpy(D->qacc, qdd, sizeof(double) * M->nv);
}

static void idm(void) {
  set_state(1);
  mj_kinematics(M, D);
  mj_comPos(M, D);
  mj_comVel(M, D);
  mj_rne(M, D, 1, out);
  sink = out[0];
}

static void inertia(void) {
  memcpy(D->qpos, q, sizeof(double) * M->nq);
  mj_kinematics(M, D);
  mj_comPos(M, D);
  mj_crb(M, D);
  mj_fullM(M, D, out);
  sink = out[0];
}

static void forward(void) {
  set_state(0);
  memcpy(D->ctrl, tau, sizeof(double) * M->nu);
  mj_forward(M, D);
  sink = D->qacc[0];
}

static void dgm(void) {
  memcpy(D->qpos, q, sizeof(double) * M->nq);
  mj_kinematics(M, D);
  sink = D->site_xpos[0];
}

static void jacobian(void) {
  memcpy(D->qpos, q, sizeof(double) * M->nq);
  mj_kinematics(M, D);
  mj_comPos(M, D);
  mj_jacSite(M, D, jacp, jacr, 0);
  sink = jacp[0];
}

static double best_us(void (*f)(void)) {
  long n = 1;
  double dt;
  for (;;) {
    double t0 = now();
    for (long i = 0; i < n; i++) f();
    dt = now() - t0;
    if (dt > 1e-3) break;
    n *= 4;
  }
  n = (long)(n * 5e-3 / dt) + 1;
  double best = 1e30;
  for (int r = 0; r < 31; r++) {
    double t0 = now();
    for (long i = 0; i < n; i++) f();
    double us = (now() - t0) / n * 1e6;
    if (us < best) best = us;
  }
  return best;
}

int main(int argc, char** argv) {
  char err[1000];
  if (argc < 2) {
    fprintf(stderr, "usage: %s MODEL.xml q.. qd.. qdd.. tau..\n", argv[0]);
    return 2;
  }
  mjModel* m = mj_loadXML(argv[1], NULL, err, sizeof err);
  if (!m) {
    fprintf(stderr, "cannot load %s: %s\n", argv[1], err);
    return 1;
  }
  int nv = m->nv;
  if (argc != 2 + 4 * nv) {
    fprintf(stderr, "expected %d numbers (q, qd, qdd, tau), got %d\n", 4 * nv, argc - 2);
    return 2;
  }
  for (int i = 0; i < nv; i++) {
    q[i] = atof(argv[2 + i]);
    qd[i] = atof(argv[2 + nv + i]);
    qdd[i] = atof(argv[2 + 2 * nv + i]);
    tau[i] = atof(argv[2 + 3 * nv + i]);
  }
  M = m;
  D = mj_makeData(m);
  printf("idm %.4f\n", best_us(idm));
  printf("inertia %.4f\n", best_us(inertia));
  printf("forward %.4f\n", best_us(forward));
  printf("dgm %.4f\n", best_us(dgm));
  printf("jacobian %.4f\n", best_us(jacobian));
  mj_deleteData(D);
  mj_deleteModel(m);
  return 0;
}
