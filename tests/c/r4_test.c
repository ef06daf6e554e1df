/* C99 test of the r4 C ABI.
 *
 *   r4_test MODEL.r4 INPUTS.txt
 *
 * INPUTS.txt: one row per line, obs_dim + act_dim floats. Prints, for each
 * row, the bits of r4_reward as 8 hex digits; then "batch" rows of
 * r4_reward_batch bits, the return over all rows, and runs every bad-input
 * case (sizes past PTRDIFF_MAX included) and every reward call on a thread
 * with a small stack (R4_SMALL_STACK bytes, default 256 KiB), exiting
 * non-zero on the first failure. */
#define _POSIX_C_SOURCE 200809L
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "r4.h"

static int failures = 0;
#define CHECK(cond)                                                           \
  do {                                                                        \
    if (!(cond)) {                                                            \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      failures++;                                                             \
    }                                                                         \
  } while (0)

static unsigned int bits(float f) {
  unsigned int u;
  memcpy(&u, &f, sizeof u);
  return u;
}

static unsigned char *read_all(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  unsigned char *buf;
  long n;
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  n = ftell(f);
  fseek(f, 0, SEEK_SET);
  buf = (unsigned char *)malloc((size_t)n);
  if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
    free(buf);
    buf = NULL;
  }
  fclose(f);
  *len = (size_t)n;
  return buf;
}

/* Every reward entry point on a thread of its own with a small stack. */
struct small_stack_job {
  const r4_model *model;
  const float *obs, *act;
  size_t obs_len, act_len, rows;
  float *out;
  int ok;
};

static void *small_stack_run(void *arg) {
  struct small_stack_job *j = (struct small_stack_job *)arg;
  float r = 0.0f, m = 0.0f, s = 0.0f;
  double g = 0.0;
  j->ok = r4_reward(j->model, j->obs, j->obs_len, j->act, j->act_len, &r) == R4_OK &&
          r4_reward_ensemble(j->model, j->obs, j->obs_len, j->act, j->act_len, &m, &s) == R4_OK &&
          r4_reward_batch(j->model, j->obs, j->act, j->rows, j->out) == R4_OK &&
          r4_return(j->model, j->obs, j->act, j->rows, &g) == R4_OK;
  return NULL;
}

static int on_small_stack(struct small_stack_job *job) {
  pthread_attr_t attr;
  pthread_t t;
  /* R4_SMALL_STACK bytes (scripts/c-tests.sh sets 16384 for the release
   * library); unset, 256 KiB, which a debug build needs. */
  const char *env = getenv("R4_SMALL_STACK");
  size_t size = env ? (size_t)strtoul(env, NULL, 10) : (size_t)262144;
  if (size < (size_t)PTHREAD_STACK_MIN) size = (size_t)PTHREAD_STACK_MIN;
  if (pthread_attr_init(&attr) != 0) return 0;
  if (pthread_attr_setstacksize(&attr, size) != 0) return 0;
  if (pthread_create(&t, &attr, small_stack_run, job) != 0) return 0;
  pthread_join(t, NULL);
  pthread_attr_destroy(&attr);
  return job->ok;
}

int main(int argc, char **argv) {
  r4_model *model = NULL;
  r4_model_info info;
  size_t len = 0, rows = 0, cap = 64, i, d, need = 0;
  unsigned char *bytes;
  float *data, *obs, *act, *out, r = 0.0f, mean = 0.0f, sd = 0.0f, sentinel = 12345.0f;
  double ret = 0.0;
  FILE *in;
  void *mem;
  r4_model *placed = NULL;

  if (argc != 3) {
    fprintf(stderr, "usage: %s MODEL.r4 INPUTS.txt\n", argv[0]);
    return 2;
  }
  CHECK(strlen(r4_version()) > 0);
  CHECK(strcmp(r4_status_message(R4_OK), "success") == 0);
  CHECK(strcmp(r4_status_message(9999), "unknown status") == 0);
  CHECK(strcmp(r4_status_message(-1), "unknown status") == 0);

  CHECK(r4_model_from_file(argv[1], &model) == R4_OK);
  if (!model) return 1;
  CHECK(r4_model_get_info(model, &info) == R4_OK);
  d = info.obs_dim + info.act_dim;

  in = fopen(argv[2], "r");
  if (!in) return 2;
  data = (float *)malloc(cap * d * sizeof(float));
  for (;;) {
    float v;
    size_t k;
    if (fscanf(in, "%f", &v) != 1) break;
    if (rows == cap) {
      cap *= 2;
      data = (float *)realloc(data, cap * d * sizeof(float));
    }
    data[rows * d] = v;
    for (k = 1; k < d; k++) {
      if (fscanf(in, "%f", &data[rows * d + k]) != 1) return 2;
    }
    rows++;
  }
  fclose(in);

  obs = (float *)malloc((rows + 1) * info.obs_dim * sizeof(float));
  act = (float *)malloc((rows + 1) * (info.act_dim + 1) * sizeof(float));
  out = (float *)malloc((rows + 1) * sizeof(float));
  for (i = 0; i < rows; i++) {
    memcpy(obs + i * info.obs_dim, data + i * d, info.obs_dim * sizeof(float));
    memcpy(act + i * info.act_dim, data + i * d + info.obs_dim, info.act_dim * sizeof(float));
  }

  for (i = 0; i < rows; i++) {
    CHECK(r4_reward(model, obs + i * info.obs_dim, info.obs_dim, act + i * info.act_dim, info.act_dim, &r) == R4_OK);
    CHECK(r4_reward_ensemble(model, obs + i * info.obs_dim, info.obs_dim, act + i * info.act_dim, info.act_dim,
                             &mean, &sd) == R4_OK);
    CHECK(bits(mean) == bits(r));
    /* the caller compares the std's bits with the library's own */
    printf("%08x std %08x\n", bits(r), bits(sd));
  }
  CHECK(r4_reward_batch(model, obs, act, rows, out) == R4_OK);
  for (i = 0; i < rows; i++) printf("batch %08x\n", bits(out[i]));
  {
    /* The layers, and a parameter count rebuilt from them that must match. */
    size_t widths[16], k, in_width = info.obs_dim + info.act_dim, params = 0;
    r4_activation hidden_act = R4_ACTIVATION_RELU;
    r4_output_activation out_act = R4_OUTPUT_LINEAR;
    CHECK(info.hidden_layers <= 16);
    CHECK(r4_model_get_layers(model, widths, 16, &hidden_act, &out_act) == R4_OK);
    printf("layers");
    for (k = 0; k < info.hidden_layers; k++) {
      printf("%s%zu", k ? "," : " ", widths[k]);
      params += (in_width + 1) * widths[k];
      in_width = widths[k];
    }
    params += in_width + 1;
    CHECK(params == info.params_per_member);
    printf(" act %d out %d\n", (int)hidden_act, (int)out_act);
    if (info.hidden_layers > 0) {
      CHECK(r4_model_get_layers(model, widths, info.hidden_layers - 1, &hidden_act, &out_act) ==
            R4_BUFFER_TOO_SMALL);
      CHECK(r4_model_get_layers(model, NULL, 16, &hidden_act, &out_act) == R4_NULL_POINTER);
    }
    CHECK(r4_model_get_layers(NULL, widths, 16, &hidden_act, &out_act) == R4_NULL_POINTER);
    CHECK(r4_model_get_layers(model, widths, 16, NULL, &out_act) == R4_NULL_POINTER);
    CHECK(r4_model_get_layers(model, widths, 16, &hidden_act, NULL) == R4_NULL_POINTER);
  }
  CHECK(r4_return(model, obs, act, rows, &ret) == R4_OK);
  printf("return %.17g\n", ret);
  {
    struct small_stack_job job;
    job.model = model;
    job.obs = obs;
    job.act = act;
    job.obs_len = info.obs_dim;
    job.act_len = info.act_dim;
    job.rows = rows;
    job.out = out;
    job.ok = 0;
    CHECK(on_small_stack(&job));
  }

  /* Heap-free placement in caller memory. */
  bytes = read_all(argv[1], &len);
  CHECK(bytes != NULL);
  CHECK(r4_model_required_size(bytes, len, &need) == R4_OK);
  mem = malloc(need + 1);
  CHECK(r4_model_init(bytes, len, (char *)mem + 1, need - 1, &placed) == R4_BUFFER_TOO_SMALL);
  CHECK(placed == NULL);
  CHECK(r4_model_init(bytes, len, (char *)mem + 1, need, &placed) == R4_OK); /* any alignment */
  if (placed && rows > 0) {
    float r2 = 0.0f;
    CHECK(r4_reward(placed, obs, info.obs_dim, act, info.act_dim, &r2) == R4_OK);
    CHECK(r4_reward(model, obs, info.obs_dim, act, info.act_dim, &r) == R4_OK);
    CHECK(bits(r2) == bits(r));
  }
  r4_model_free(placed); /* a no-op for placed models */

  /* Bad inputs: statuses, and outputs left untouched. */
  r = sentinel;
  CHECK(r4_reward(NULL, obs, info.obs_dim, act, info.act_dim, &r) == R4_NULL_POINTER);
  CHECK(r4_reward(model, NULL, info.obs_dim, act, info.act_dim, &r) == R4_NULL_POINTER);
  CHECK(r4_reward(model, obs, info.obs_dim, act, info.act_dim, NULL) == R4_NULL_POINTER);
  CHECK(r4_reward(model, obs, info.obs_dim - 1, act, info.act_dim, &r) == R4_LENGTH_MISMATCH);
  CHECK(r4_reward(model, obs, info.obs_dim, act, info.act_dim + 1, &r) == R4_LENGTH_MISMATCH);
  CHECK(r4_reward(model, obs, 0, act, info.act_dim, &r) == R4_LENGTH_MISMATCH);
  obs[0] = NAN;
  CHECK(r4_reward(model, obs, info.obs_dim, act, info.act_dim, &r) == R4_NON_FINITE_INPUT);
  CHECK(r4_reward_batch(model, obs, act, rows, out) == R4_NON_FINITE_INPUT);
  obs[0] = INFINITY;
  CHECK(r4_reward(model, obs, info.obs_dim, act, info.act_dim, &r) == R4_NON_FINITE_INPUT);
  CHECK(r == sentinel);
  CHECK(r4_reward_batch(model, NULL, act, rows, out) == R4_NULL_POINTER);
  CHECK(r4_reward_batch(model, obs, act, rows, NULL) == R4_NULL_POINTER);
  CHECK(r4_reward_batch(model, obs, act, 0, NULL) == R4_OK);
  CHECK(r4_reward_batch(model, obs, act, (size_t)-1, out) == R4_LENGTH_MISMATCH);
  {
    /* Sizes whose bytes pass PTRDIFF_MAX while the element count does not
     * overflow size_t: refused before any slice is formed. */
    size_t huge = (size_t)PTRDIFF_MAX / (sizeof(float) * info.obs_dim) + 1;
    CHECK(r4_reward_batch(model, obs, act, huge, out) == R4_LENGTH_MISMATCH);
    CHECK(r4_return(model, obs, act, huge, &ret) == R4_LENGTH_MISMATCH);
    CHECK(r4_reward(model, obs, (size_t)PTRDIFF_MAX / 2, act, info.act_dim, &r) == R4_LENGTH_MISMATCH);
    CHECK(r4_model_from_bytes(bytes, (size_t)PTRDIFF_MAX + 1, &placed) == R4_LENGTH_MISMATCH);
  }
  CHECK(r4_return(model, obs, act, rows, NULL) == R4_NULL_POINTER);
  CHECK(r4_reward_ensemble(model, obs + info.obs_dim, info.obs_dim, act, info.act_dim, NULL, &sd) ==
        R4_NULL_POINTER);
  CHECK(r4_model_get_info(NULL, &info) == R4_NULL_POINTER);
  CHECK(r4_model_get_info(model, NULL) == R4_NULL_POINTER);

  {
    r4_model *bad = NULL;
    unsigned char *copy = (unsigned char *)malloc(len);
    memcpy(copy, bytes, len);
    CHECK(r4_model_from_bytes(NULL, len, &bad) == R4_NULL_POINTER);
    CHECK(r4_model_from_bytes(bytes, len, NULL) == R4_NULL_POINTER);
    CHECK(r4_model_from_bytes(bytes, len / 2, &bad) == R4_TRUNCATED);
    CHECK(r4_model_from_bytes(bytes, 0, &bad) == R4_TRUNCATED);
    copy[len / 2] ^= 0x10;
    CHECK(r4_model_from_bytes(copy, len, &bad) == R4_CHECKSUM_MISMATCH);
    copy[len / 2] ^= 0x10;
    copy[0] = 'X';
    CHECK(r4_model_from_bytes(copy, len, &bad) == R4_BAD_MAGIC);
    copy[0] = 'R';
    copy[4] = 9;
    CHECK(r4_model_from_bytes(copy, len, &bad) == R4_UNSUPPORTED_VERSION);
    CHECK(bad == NULL);
    CHECK(r4_model_from_file("/nonexistent/model.r4", &bad) == R4_IO_ERROR);
#ifdef __linux__
    /* An endless file without the magic is refused after its first bytes. */
    CHECK(r4_model_from_file("/dev/zero", &bad) == R4_BAD_MAGIC);
#endif
    CHECK(r4_model_from_file(NULL, &bad) == R4_NULL_POINTER);
    CHECK(r4_model_required_size(bytes, len, NULL) == R4_NULL_POINTER);
    CHECK(r4_model_init(bytes, len, NULL, need, &bad) == R4_NULL_POINTER);
    free(copy);
  }
  r4_model_free(NULL);
  r4_model_free(model);
  free(mem);
  free(bytes);
  free(data);
  free(obs);
  free(act);
  free(out);
  if (failures) fprintf(stderr, "%d check(s) failed\n", failures);
  return failures ? 1 : 0;
}
