// The signal part of a unit's next input vector (PVM_SPEC.md §2.2: S, derivative, integral, error and
// t-2 blocks), the unit's two layer-statistics sums, and the update of its past and integral (internal
// to pvm_network). Network::build_next_input calls one_pass; by_block is the plain form it is tested
// against, bit for bit.
#pragma once

namespace pvm::features {

struct Options {
  bool derivative = true, integral = true, error = true, t_minus_2 = false;
  bool predicted_minus_actual = true;  // the error feature's sign (ErrorSign::kPredictedMinusActual)
  float tau = 0.5f;
};

// What both paths read and write. The signal is `blocks` blocks of `block_size[b]` values (n in all);
// a_new receives each block's features in turn; err and pers are sum |S - pred| and sum |S - past| (in
// double: eight partial sums, value i in sum i mod 8, for the first 8 * floor(n / 8) values, combined
// in a fixed tree, then the rest in order). Then old_past = past, integral = tau * integral + (1 - tau)
// * S, past = S. The arrays do not overlap.
struct Unit {
  const float* sig;
  float* past;
  float* integral;
  const float* pred;
  float* a_new;
  float* old_past;
  int n;
  const int* block_size;
  int blocks;
};

// Block by block, then the statistics, then the update: three passes over the signal. Returns the
// number of a_new entries written.
int by_block(const Options& o, const Unit& u, double& err, double& pers);
// The same numbers, bit for bit, in one pass over each block (the statistics first when there are
// several blocks, in the same pass for one: layer 0's image tile, 3/4 of the green-ball models' units).
int one_pass(const Options& o, const Unit& u, double& err, double& pers);

}  // namespace pvm::features
