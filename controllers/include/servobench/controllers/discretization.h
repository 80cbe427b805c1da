// Exact zero-order-hold discretization, Eq. (15)-(17) done right.
//
//   [A  B]         ( [A_c  B_c]     )
//   [0  I]  =  exp ( [ 0    0 ] * h )        (augmented matrix exponential)
//
// Departure from the paper (docs/architecture.md, "Discrete model"): the A, B printed
// in (16)-(17) are not a consistent ZOH of (11)-(12) (a 1/2 M^-1 block lacks
// a factor h; r and H are unexplained). We compute the exponential instead
// and test it against fine-step integration of the continuous model.
#pragma once

#include "servobench/controllers/quadrotor_model.h"

namespace servobench::controllers {

struct DiscreteLinearModel {
  MatrixA A;
  MatrixB B;
  double period_s = 0.0;
};

// Valid for any period_s > 0 (scaling and squaring inside Eigen's exp()).
DiscreteLinearModel DiscretizeZoh(const MatrixA& A_c, const MatrixB& B_c, double period_s);

}  // namespace servobench::controllers
