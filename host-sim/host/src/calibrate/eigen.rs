//! Eigen-decompositions of small symmetric matrices: the registration covariance (3 x 3) and
//! the tilt curvature (2 x 2).

/// Eigenvalues and unit eigenvectors of a symmetric 2 x 2 matrix, ascending.
pub fn symmetric_eigen2(a: &[[f64; 2]; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
    let (p, q, r) = (a[0][0], 0.5 * (a[0][1] + a[1][0]), a[1][1]);
    let m = 0.5 * (p + r);
    let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let (l1, l2) = (m - d, m + d);
    let theta = 0.5 * (2.0 * q).atan2(p - r);
    // the larger eigenvalue's direction is at theta
    let v2 = [theta.cos(), theta.sin()];
    let v1 = [-v2[1], v2[0]];
    ([l1, l2], [v1, v2])
}

/// Eigen-decomposition of a symmetric 3x3 matrix by Jacobi rotations: eigenvalues and unit
/// eigenvectors.
pub fn symmetric_eigen3(a: &[[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut m = *a;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        if off < 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in m.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - s * y;
                row[q] = s * x + c * y;
            }
            for k in 0..3 {
                let (x, y) = (m[p][k], m[q][k]);
                m[p][k] = c * x - s * y;
                m[q][k] = s * x + c * y;
            }
            for row in v.iter_mut() {
                let (x, y) = (row[p], row[q]);
                row[p] = c * x - s * y;
                row[q] = s * x + c * y;
            }
        }
    }
    let evals = [m[0][0], m[1][1], m[2][2]];
    let evecs = [
        [v[0][0], v[1][0], v[2][0]],
        [v[0][1], v[1][1], v[2][1]],
        [v[0][2], v[1][2], v[2][2]],
    ];
    (evals, evecs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen2_reconstructs_and_orders() {
        for a in [
            [[2.0, 0.3], [0.3, 1.0]],
            [[1.0, -0.7], [-0.7, 1.0]],
            [[0.5, 0.0], [0.0, 3.0]],
        ] {
            let (e, v) = symmetric_eigen2(&a);
            assert!(e[0] <= e[1]);
            for k in 0..2 {
                let n = v[k][0].hypot(v[k][1]);
                assert!((n - 1.0).abs() < 1e-12);
                for i in 0..2 {
                    let av = a[i][0] * v[k][0] + a[i][1] * v[k][1];
                    assert!((av - e[k] * v[k][i]).abs() < 1e-12, "{a:?}");
                }
            }
        }
    }

    #[test]
    fn eigen3_reconstructs() {
        let a = [[2.0, 0.3, -0.1], [0.3, 1.0, 0.2], [-0.1, 0.2, 0.5]];
        let (e, v) = symmetric_eigen3(&a);
        for k in 0..3 {
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i][j] * v[k][j]).sum();
                assert!((av - e[k] * v[k][i]).abs() < 1e-10);
            }
        }
    }
}
