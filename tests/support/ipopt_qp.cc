#include "ipopt_qp.h"

#include <algorithm>
#include <exception>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>

namespace servobench::testing {

bool SparseQpTnlp::get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) {
  n = num_vars_;
  m = num_rows_;
  nnz_jac_g = static_cast<Index>(jac_val_.size());
  nnz_h_lag = static_cast<Index>(hess_val_.size());
  style = C_STYLE;
  return true;
}

bool SparseQpTnlp::eval_g(Index, const Number* x, bool, Index, Number* g) {
  std::fill(g, g + num_rows_, 0.0);
  for (std::size_t e = 0; e < jac_val_.size(); ++e) g[jac_row_[e]] += jac_val_[e] * x[jac_col_[e]];
  return true;
}

bool SparseQpTnlp::eval_jac_g(Index, const Number*, bool, Index, Index nele, Index* iRow, Index* jCol,
                              Number* values) {
  for (Index e = 0; e < nele; ++e) {
    if (values == nullptr) {
      iRow[e] = jac_row_[e];
      jCol[e] = jac_col_[e];
    } else {
      values[e] = jac_val_[e];
    }
  }
  return true;
}

bool SparseQpTnlp::eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index nele,
                          Index* iRow, Index* jCol, Number* values) {
  for (Index e = 0; e < nele; ++e) {
    if (values == nullptr) {
      iRow[e] = hess_row_[e];
      jCol[e] = hess_col_[e];
    } else {
      values[e] = obj_factor * hess_val_[e];
    }
  }
  return true;
}

void SparseQpTnlp::finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*, const Number*,
                                     Index, const Number*, const Number*, Number, const Ipopt::IpoptData*,
                                     Ipopt::IpoptCalculatedQuantities*) {
  finalized_ = true;
  solution_.assign(x, x + n);
}

void SparseQpTnlp::AddJac(Index row, Index col, double value) {
  if (value == 0.0) return;
  jac_row_.push_back(row);
  jac_col_.push_back(col);
  jac_val_.push_back(value);
}

void SparseQpTnlp::AddHess(Index row, Index col, double value) {
  if (value == 0.0) return;
  hess_row_.push_back(row);
  hess_col_.push_back(col);
  hess_val_.push_back(value);
}

IpoptRun RunIpopt(const Ipopt::SmartPtr<SparseQpTnlp>& tnlp, const IpoptTolerances& tolerances) {
  IpoptRun run;
  try {
    Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
    Ipopt::OptionsList& opt = *app->Options();
    opt.SetIntegerValue("print_level", 0);
    opt.SetStringValue("sb", "yes");
    opt.SetStringValue("linear_solver", "mumps");
    opt.SetStringValue("mu_strategy", "adaptive");
    opt.SetStringValue("hessian_constant", "yes");
    opt.SetStringValue("jac_c_constant", "yes");
    opt.SetStringValue("jac_d_constant", "yes");
    opt.SetNumericValue("bound_relax_factor", 0.0);
    opt.SetStringValue("honor_original_bounds", "yes");
    opt.SetNumericValue("tol", tolerances.tol);
    opt.SetNumericValue("constr_viol_tol", tolerances.constr_viol);
    opt.SetNumericValue("dual_inf_tol", tolerances.dual_inf);
    opt.SetNumericValue("compl_inf_tol", tolerances.compl_inf);
    opt.SetIntegerValue("max_iter", 3000);
    const Ipopt::ApplicationReturnStatus init = app->Initialize();
    if (init != Ipopt::Solve_Succeeded) {
      run.message = std::string("Ipopt Initialize: ") + IpoptStatusName(init);
      return run;
    }
    run.status = app->OptimizeTNLP(Ipopt::SmartPtr<Ipopt::TNLP>(Ipopt::GetRawPtr(tnlp)));
    run.ran = true;
    run.message = IpoptStatusName(run.status);
    if (Ipopt::IsValid(app->Statistics())) run.iterations = app->Statistics()->IterationCount();
  } catch (const std::exception& e) {
    run.ran = false;
    run.message = std::string("exception: ") + e.what();
  } catch (...) {
    run.ran = false;
    run.message = "unknown exception";
  }
  return run;
}

const char* IpoptStatusName(Ipopt::ApplicationReturnStatus status) {
  switch (status) {
    case Ipopt::Solve_Succeeded: return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates: return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop: return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found: return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed: return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option: return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception: return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory: return "Insufficient_Memory";
    case Ipopt::Internal_Error: return "Internal_Error";
  }
  return "unknown Ipopt status";
}

}  // namespace servobench::testing
