//! Controller coefficients printed in chapter 5 of the dissertation (descending powers of s,
//! nondimensional time). Their validity checks live in the tests and in docs/controllers.md.

/// H-infinity controller K(s), eq. 5.37 (numerator).
pub const HINF_NUM: [f64; 6] = [178.9, 3318.0, 4.161e4, 3.879e5, 1.929e6, 4.41e6];
/// H-infinity controller K(s), eq. 5.37 (denominator).
pub const HINF_DEN: [f64; 7] = [1.0, 200.9, 5439.0, 7.593e4, 6.178e5, 3.496e6, 3.49e4];

/// TDOF feedback part K_y = 0.0914 (s + 10)/s, eq. 5.39 (numerator).
pub const TDOF_KY_NUM: [f64; 2] = [0.0914, 0.914];
/// TDOF feedback part K_y, eq. 5.39 (denominator).
pub const TDOF_KY_DEN: [f64; 2] = [1.0, 0.0];

/// TDOF pre-filter K_r, eq. 5.41 as printed (numerator).
pub const TDOF_KR_NUM: [f64; 7] = [38.29, 768.0, 9785.0, 8.71e4, 4.05e5, 9e5, 1e6];
/// TDOF pre-filter K_r, eq. 5.41 as printed (denominator = (s + 10)^6). It was built from
/// T_ref = 1/(0.1 s + 1)^5 (stable, unit DC gain), not from the printed eq. 5.40
/// 1/(0.1 s - 1)^5 (poles at s = +10, DC gain -1).
pub const TDOF_KR_DEN: [f64; 7] = [1.0, 60.0, 1500.0, 2e4, 1.5e5, 6e5, 1e6];

/// Open-loop valve command, Table 5.1 (A_v = 0.8).
pub const OPEN_LOOP_COMMAND: f64 = 0.8;
