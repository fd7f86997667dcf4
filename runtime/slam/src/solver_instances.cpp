// The solver, instantiated once for the library: its sources are compiled with
// FURROW_SOLVER_EXTERN_TEMPLATES (CMakeLists.txt), which declares the instantiations extern
// (end of furrow/solver/levenberg_marquardt.hpp), so tracking, local mapping and the loose
// fusion do not each instantiate it again. Both scalars, as the macro declares both extern.
#include "furrow/solver/levenberg_marquardt.hpp"

template class furrow::solver::LevenbergMarquardt<float>;
template class furrow::solver::LevenbergMarquardt<double>;
