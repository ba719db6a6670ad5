// The Dormand-Prince 5(4) tableau (Hairer, Norsett & Wanner, Solving ODEs I, II.5), shared
// by the free-step method on the continuous PD (dopri5.cpp) and the sampled loop's steps
// over each held tick (sampled.cpp): nodes, the weights of the order-5 solution (= the last
// row, FSAL) and of its error estimate (order 5 - 4, the step-size exponent 1/5).

#pragma once

namespace pd_ilc::dopri5 {

constexpr double kC[7] = {0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0};
constexpr double kA[7][6] = {
    {},
    {0.2},
    {3.0 / 40.0, 9.0 / 40.0},
    {44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0},
    {19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0},
    {9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0},
    {35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0}};
constexpr double kE[7] = {71.0 / 57600.0,      0.0, -71.0 / 16695.0, 71.0 / 1920.0,
                          -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0};
// The step-size controller's exponent: 1 / (the error estimate's order 4 + 1).
constexpr double kExponent = 0.2;

}  // namespace pd_ilc::dopri5
