// What the two Ipopt reference solvers (reference_qp.h, reference_ltv_qp.h)
// share: a TNLP for a convex QP with linear rows, stated as sparse triplets
// (constant Jacobian, constant lower-triangular Hessian of the cost), and one
// way to run Ipopt on it. Tests only; includes Ipopt, so only the reference
// solvers' .cc files include it.
#pragma once

#include <string>
#include <vector>

#include <IpTNLP.hpp>

namespace servobench::testing {

// A QP as Ipopt sees it. A subclass adds its Jacobian and Hessian entries
// with AddJac/AddHess (zeros are dropped), sets num_vars_ and num_rows_, and
// provides the bounds, the start, the cost and its gradient. Rows are
// evaluated from the triplets: g = J x.
class SparseQpTnlp : public Ipopt::TNLP {
 public:
  using Index = Ipopt::Index;
  using Number = Ipopt::Number;

  const std::vector<Number>& solution() const { return solution_; }
  bool finalized() const { return finalized_; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override;
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override;
  bool eval_jac_g(Index, const Number*, bool, Index, Index nele, Index* iRow, Index* jCol, Number* values) override;
  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index nele, Index* iRow,
              Index* jCol, Number* values) override;
  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override;

 protected:
  void AddJac(Index row, Index col, double value);
  void AddHess(Index row, Index col, double value);  // lower triangle, row >= col

  Index num_vars_ = 0;
  Index num_rows_ = 0;

 private:
  std::vector<Index> jac_row_, jac_col_, hess_row_, hess_col_;
  std::vector<Number> jac_val_, hess_val_, solution_;
  bool finalized_ = false;
};

// Ipopt's stopping tolerances (its options tol, constr_viol_tol,
// dual_inf_tol, compl_inf_tol).
struct IpoptTolerances {
  double tol = 1e-12;
  double constr_viol = 1e-12;
  double dual_inf = 1e-9;
  double compl_inf = 1e-12;
};

struct IpoptRun {
  bool ran = false;  // Ipopt was initialised and returned (the status below is Ipopt's)
  Ipopt::ApplicationReturnStatus status = Ipopt::Internal_Error;
  std::string message;  // the status' name, or why Ipopt did not run
  int iterations = 0;
};

// Runs Ipopt (MUMPS, adaptive mu, constant derivatives, no bound relaxation,
// 3000 iterations at most, silent) on `tnlp`. Never throws.
IpoptRun RunIpopt(const Ipopt::SmartPtr<SparseQpTnlp>& tnlp, const IpoptTolerances& tolerances);

const char* IpoptStatusName(Ipopt::ApplicationReturnStatus status);

}  // namespace servobench::testing
