//! `Arm`: the core's planar 3-link [`Arm`] model — kinematics and the terms
//! of M(θ)θ̈ + C(θ,θ̇)θ̇ + G(θ) = τ − Jᵀ F_c (Eq. 7). Angles in rad: θ1
//! absolute from +x, θ2, θ3 relative; positions in m; gravity along −y.

use crate::convert::rows;
use crate::errors::{detached, param_err};
use excav_core::{Arm, ArmParams, Elbow, Error};
use nalgebra::{SVector, Vector2, Vector3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The planar 3-link digging arm (Table 2 defaults).
#[pyclass(name = "Arm", frozen, module = "excav._excav")]
pub struct PyArm {
    /// The core arm.
    pub inner: Arm,
}

/// The elbow branch from its name.
pub fn elbow_arg(py: Python<'_>, elbow: &str) -> PyResult<Elbow> {
    match elbow {
        "up" => Ok(Elbow::Up),
        "down" => Ok(Elbow::Down),
        other => Err(param_err(
            py,
            Some("elbow"),
            &format!(
                "elbow: expected \"up\" or \"down\", got {:?}",
                excav_core::error::cut(other)
            ),
        )),
    }
}

/// Exactly `N` finite numbers from a sequence or iterable (reading at most
/// `N + 1` items).
fn vec_n<const N: usize>(arg: &Bound<'_, PyAny>, what: &str) -> PyResult<SVector<f64, N>> {
    crate::convert::fixed::<N>(arg, what)
}

fn q3(q: &Bound<'_, PyAny>) -> PyResult<Vector3<f64>> {
    vec_n::<3>(q, "q")
}

fn qd3(qd: &Bound<'_, PyAny>) -> PyResult<Vector3<f64>> {
    vec_n::<3>(qd, "qd")
}

/// `values` if every one is finite, else a ParameterError naming `arg`: the
/// arm's formulas overflow for arguments this large (finite in, finite out
/// or raise).
fn finite<T: AsRef<[f64]>>(py: Python<'_>, method: &str, arg: &str, values: T) -> PyResult<T> {
    if values.as_ref().iter().all(|v| v.is_finite()) {
        Ok(values)
    } else {
        Err(param_err(
            py,
            Some(arg),
            &format!(
                "{method}: the result overflows (is not finite) for this {arg}; \
                 use values of a size the arm can reach"
            ),
        ))
    }
}

/// As [`finite`] for nested rows.
fn finite_rows(
    py: Python<'_>,
    method: &str,
    arg: &str,
    m: Vec<Vec<f64>>,
) -> PyResult<Vec<Vec<f64>>> {
    let flat: Vec<f64> = m.iter().flatten().copied().collect();
    finite(py, method, arg, flat)?;
    Ok(m)
}

fn list3(v: &Vector3<f64>) -> Vec<f64> {
    v.iter().copied().collect()
}

fn list2(v: &Vector2<f64>) -> Vec<f64> {
    vec![v[0], v[1]]
}

impl PyArm {
    /// Converts the joint state (q, q̇) from Python, then runs `f` on the
    /// core arm with the GIL released.
    fn at_state<T: Send>(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        f: impl FnOnce(&Arm, &Vector3<f64>, &Vector3<f64>) -> T + Send,
    ) -> PyResult<T> {
        let (q, qd) = (q3(q)?, qd3(qd)?);
        let arm = &self.inner;
        Ok(py.detach(|| f(arm, &q, &qd)))
    }
}

#[pymethods]
impl PyArm {
    /// Builds an arm; every argument is keyword-only and defaults to Table 2:
    /// link_mass (2.0, 2.0, 0.5) kg, link_length (1.0, 1.0, 0.2) m,
    /// joint_mass (0.75, 0.75, 0.5) kg (shoulder, elbow, wrist point masses),
    /// gravity 9.81 m/s² along −y.
    #[new]
    #[pyo3(signature = (*, link_mass = None, link_length = None, joint_mass = None, gravity = None))]
    fn new(
        py: Python<'_>,
        link_mass: Option<&Bound<'_, PyAny>>,
        link_length: Option<&Bound<'_, PyAny>>,
        joint_mass: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut p = ArmParams::default();
        if let Some(v) = link_mass {
            p.link_mass = vec_n::<3>(v, "link_mass")?.into();
        }
        if let Some(v) = link_length {
            p.link_length = vec_n::<3>(v, "link_length")?.into();
        }
        if let Some(v) = joint_mass {
            p.joint_mass = vec_n::<3>(v, "joint_mass")?.into();
        }
        if let Some(v) = gravity {
            p.gravity = crate::convert::number(v, "gravity")?;
        }
        let inner = detached(py, move || Arm::try_new(p))?;
        Ok(PyArm { inner })
    }

    /// The parameters: link_mass, link_length, joint_mass (3-lists) and gravity.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.params();
        let d = PyDict::new(py);
        d.set_item("link_mass", p.link_mass.to_vec())?;
        d.set_item("link_length", p.link_length.to_vec())?;
        d.set_item("joint_mass", p.joint_mass.to_vec())?;
        d.set_item("gravity", p.gravity)?;
        Ok(d)
    }

    /// Tip position [x, y] (m) at joint angles q (rad).
    fn fk(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let q = q3(q)?;
        let arm = &self.inner;
        finite(py, "fk", "q", list2(&py.detach(|| arm.tip(&q))))
    }

    /// Positions [[x, y], ...] (m) of the base, elbow, wrist and bucket tip at q (rad).
    fn joint_positions(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
        let q = q3(q)?;
        let arm = &self.inner;
        let pts = py.detach(|| arm.joint_positions(&q));
        finite_rows(py, "joint_positions", "q", pts.iter().map(list2).collect())
    }

    /// Tip Jacobian ∂(x, y)/∂θ at q, 2×3 nested lists (m/rad).
    fn jacobian(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
        let q = q3(q)?;
        let arm = &self.inner;
        finite_rows(py, "jacobian", "q", rows(&py.detach(|| arm.jacobian(&q))))
    }

    /// Task Jacobian ∂(x, y, φ3)/∂θ at q (the tip Jacobian plus the bucket-angle row), 3×3.
    fn task_jacobian(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
        let q = q3(q)?;
        let arm = &self.inner;
        finite_rows(
            py,
            "task_jacobian",
            "q",
            rows(&py.detach(|| arm.task_jacobian(&q))),
        )
    }

    /// Joint angles [θ1, θ2, θ3] (rad) putting the tip at (x, y) m with bucket
    /// absolute angle phi (rad) on the elbow branch "up" (default) or "down";
    /// ParameterError if the point is out of reach.
    #[pyo3(signature = (x, y, phi, *, elbow = "up"))]
    fn ik(&self, py: Python<'_>, x: f64, y: f64, phi: f64, elbow: &str) -> PyResult<Vec<f64>> {
        let elbow = elbow_arg(py, elbow)?;
        if !(x.is_finite() && y.is_finite() && phi.is_finite()) {
            return Err(param_err(
                py,
                Some("x, y, phi"),
                &format!("ik: expected finite x, y, phi, got ({x}, {y}, {phi})"),
            ));
        }
        let arm = &self.inner;
        match py.detach(|| arm.ik(x, y, phi, elbow)) {
            Ok(q) => finite(py, "ik", "x, y, phi", list3(&q)),
            Err(Error::PathUnreachable { .. }) => Err(param_err(
                py,
                Some("x, y, phi"),
                &format!(
                    "ik: tip ({x}, {y}) m with bucket angle {phi} rad is outside the arm's workspace"
                ),
            )),
            Err(e) => Err(crate::errors::to_py(py, e)),
        }
    }

    /// Inertia matrix M(θ) at q, 3×3 (kg·m²).
    fn mass_matrix(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
        let q = q3(q)?;
        let arm = &self.inner;
        finite_rows(
            py,
            "mass_matrix",
            "q",
            rows(&py.detach(|| arm.mass_matrix(&q))),
        )
    }

    /// The vector C(θ, θ̇)θ̇ of Coriolis and centripetal torques (N·m).
    fn coriolis(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<f64>> {
        let v = self.at_state(py, q, qd, |a, q, qd| list3(&a.coriolis(q, qd)))?;
        finite(py, "coriolis", "qd", v)
    }

    /// The Coriolis matrix C(θ, θ̇) (Christoffel form, Ṁ − 2C skew), 3×3 (N·m·s).
    fn coriolis_matrix(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<Vec<f64>>> {
        let m = self.at_state(py, q, qd, |a, q, qd| rows(&a.coriolis_matrix(q, qd)))?;
        finite_rows(py, "coriolis_matrix", "qd", m)
    }

    /// Gravity torques G(θ) at q (N·m).
    fn gravity(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let q = q3(q)?;
        let arm = &self.inner;
        finite(py, "gravity", "q", list3(&py.detach(|| arm.gravity(&q))))
    }

    /// J̇(θ, θ̇)θ̇, the tip acceleration at zero joint acceleration, [x, y] (m/s²).
    fn jdot_qdot(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<f64>> {
        let v = self.at_state(py, q, qd, |a, q, qd| list2(&a.jdot_qdot(q, qd)))?;
        finite(py, "jdot_qdot", "qd", v)
    }

    /// Kinetic energy ½ θ̇ᵀ M θ̇ (J).
    fn kinetic_energy(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let e = self.at_state(py, q, qd, |a, q, qd| a.kinetic_energy(q, qd))?;
        Ok(finite(py, "kinetic_energy", "qd", [e])?[0])
    }

    /// Potential energy (J; zero with every link horizontal).
    fn potential_energy(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        let q = q3(q)?;
        let arm = &self.inner;
        let e = py.detach(|| arm.potential_energy(&q));
        Ok(finite(py, "potential_energy", "q", [e])?[0])
    }

    /// Joint accelerations (rad/s²) of the free arm: M θ̈ = τ − Cθ̇ − G − Jᵀ f_tip,
    /// with f_tip (N) the force the tip exerts on its environment.
    #[pyo3(signature = (q, qd, tau, *, f_tip = None))]
    fn forward_dynamics(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        tau: &Bound<'_, PyAny>,
        f_tip: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<f64>> {
        let (q, qd) = (q3(q)?, qd3(qd)?);
        let tau = vec_n::<3>(tau, "tau")?;
        let f = match f_tip {
            Some(f) => vec_n::<2>(f, "f_tip")?,
            None => Vector2::zeros(),
        };
        let arm = &self.inner;
        match py.detach(|| arm.forward_dynamics(&q, &qd, &tau, &f)) {
            Some(a) if a.iter().all(|v| v.is_finite()) => Ok(list3(&a)),
            Some(_) => {
                // Name the argument whose size overflows: the velocity
                // terms, the tip force through Jᵀ, else the torques.
                let (c, jf) =
                    py.detach(|| (arm.coriolis(&q, &qd), arm.jacobian(&q).transpose() * f));
                let arg = if !c.iter().all(|v| v.is_finite()) {
                    "qd"
                } else if !jf.iter().all(|v| v.is_finite()) {
                    "f_tip"
                } else {
                    "tau"
                };
                finite(py, "forward_dynamics", arg, [f64::NAN]).map(|_| Vec::new())
            }
            None => Err(crate::errors::ExcavError::new_err(
                "forward_dynamics: the mass matrix is not positive definite",
            )),
        }
    }

    fn __repr__(&self) -> String {
        let p = self.inner.params();
        format!(
            "Arm(link_mass={:?}, link_length={:?}, joint_mass={:?}, gravity={})",
            p.link_mass, p.link_length, p.joint_mass, p.gravity
        )
    }
}
