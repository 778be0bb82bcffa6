/* The C inference call l2f-export writes (--format c-header) for l2f-bench-export-c: the header
 * the build generated from tests/data/follower/precise-seed0.pb, compiled as C99 in a translation
 * unit of its own, as flight-controller firmware compiles it. Its functions are static inline, so
 * this file gives the C++ benchmark external ones to call; each adds one call and return to the
 * microseconds of l2f_policy_act. */
#include "l2f_policy.h"

void l2f_bench_exported_act(const float *observation, float *action);
int l2f_bench_exported_self_test(void);
unsigned long l2f_bench_exported_checksum(void);
int l2f_bench_exported_observation_size(void);

void l2f_bench_exported_act(const float *observation, float *action) { l2f_policy_act(observation, action); }
int l2f_bench_exported_self_test(void) { return l2f_policy_self_test(); }
unsigned long l2f_bench_exported_checksum(void) { return L2F_POLICY_CHECKSUM_CRC32; }
int l2f_bench_exported_observation_size(void) { return L2F_POLICY_OBSERVATION_SIZE; }
