#pragma once
// Area-to-area form factors (pair_form_factor.h) and view-factor matrices with their closure
// (view_factor_matrix.h): includes both, for callers that use either.
#include <cellrad/solver/pair_form_factor.h>
#include <cellrad/solver/view_factor_matrix.h>
