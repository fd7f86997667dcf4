// The solver for float and double, instantiated once for all test executables: they are
// compiled with FURROW_SOLVER_EXTERN_TEMPLATES, which declares these instantiations extern
// (end of levenberg_marquardt.hpp), so no test source instantiates the solver again.
#include "furrow/solver/levenberg_marquardt.hpp"

template class furrow::solver::LevenbergMarquardt<float>;
template class furrow::solver::LevenbergMarquardt<double>;
