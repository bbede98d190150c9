//! `wmra kinematics fk | jacobian | wln`.

use clap::Subcommand;
use serde_json::json;

use super::list::parse_list;
use super::CliError;
use crate::kinematics::{arm_jacobian, solve_wln, tool_pose, SrParams, Twist, UserWeights};
use crate::model::{RobotModel, ARM_DOF};

/// A kinematics query.
#[derive(Debug, Subcommand)]
pub enum Query {
    /// Pose of `tool` in the arm-base frame (DH frame 0).
    Fk {
        /// The 7 arm joint angles (deg), comma-separated.
        #[arg(long, allow_hyphen_values = true)]
        joints_deg: String,
        /// Print JSON: {"position_m":[x,y,z],"rotation":[[..],[..],[..]]}.
        #[arg(long)]
        json: bool,
    },
    /// The 6x7 arm Jacobian (linear then angular rows) in the arm-base frame.
    Jacobian {
        /// The 7 arm joint angles (deg), comma-separated.
        #[arg(long, allow_hyphen_values = true)]
        joints_deg: String,
        /// Print JSON: {"jacobian":[[7 values] x 6 rows]}.
        #[arg(long)]
        json: bool,
    },
    /// The 9 rates (7 arm joints rad/s, chair m/s and rad/s) for a tool twist, by eq. 2.13.
    Wln {
        /// The 7 arm joint angles (deg), comma-separated.
        #[arg(long, allow_hyphen_values = true)]
        joints_deg: String,
        /// Tool twist vx,vy,vz (m/s), wx,wy,wz (rad/s) in the arm-base frame.
        #[arg(long, allow_hyphen_values = true)]
        twist: String,
        /// User weights w1..w7, wx, wphi (positive; `inf` locks a variable) [default: all 1].
        #[arg(long)]
        weights: Option<String>,
        /// Print JSON: {"rates":[9 values],"manipulability":w}.
        #[arg(long)]
        json: bool,
    },
}

/// Answers a kinematics query.
pub fn run(model: &RobotModel, query: &Query) -> Result<(), CliError> {
    match query {
        Query::Fk { joints_deg, json } => {
            let q = joints(joints_deg)?;
            let pose = tool_pose(&model.arm, &q);
            let p = pose.translation.vector;
            let r = pose.rotation.to_rotation_matrix();
            let rows: Vec<[f64; 3]> = (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect();
            if *json {
                println!(
                    "{}",
                    json!({"position_m": [p.x, p.y, p.z], "rotation": rows})
                );
            } else {
                println!(
                    "tool position (m, arm-base frame): [{:.6}, {:.6}, {:.6}]",
                    p.x, p.y, p.z
                );
                println!("tool rotation:");
                for row in rows {
                    println!("  [{:9.6} {:9.6} {:9.6}]", row[0], row[1], row[2]);
                }
            }
        }
        Query::Jacobian { joints_deg, json } => {
            let q = joints(joints_deg)?;
            let j = arm_jacobian(&model.arm, &q);
            let rows: Vec<Vec<f64>> = (0..6)
                .map(|r| (0..ARM_DOF).map(|c| j[(r, c)]).collect())
                .collect();
            if *json {
                println!("{}", json!({ "jacobian": rows }));
            } else {
                println!("J_A (rows vx vy vz [m/rad], wx wy wz [rad/rad]; columns joints 1-7):");
                for row in rows {
                    let cells: Vec<String> = row.iter().map(|v| format!("{v:9.5}")).collect();
                    println!("  [{}]", cells.join(" "));
                }
            }
        }
        Query::Wln {
            joints_deg,
            twist,
            weights,
            json,
        } => {
            let q = joints(joints_deg)?;
            let t = Twist::from(parse_list::<6>("--twist", twist)?);
            let user = match weights {
                Some(w) => user_weights(w)?,
                None => UserWeights::default(),
            };
            let sol = solve_wln(model, &q, &t, &user, &SrParams::default());
            let rates: Vec<f64> = sol.rates.iter().copied().collect();
            if *json {
                println!(
                    "{}",
                    json!({"rates": rates, "manipulability": sol.manipulability})
                );
            } else {
                for (i, r) in rates.iter().take(ARM_DOF).enumerate() {
                    println!("arm_joint_{}: {:+.6} rad/s", i + 1, r);
                }
                println!("chair linear:  {:+.6} m/s", rates[7]);
                println!("chair angular: {:+.6} rad/s", rates[8]);
                println!(
                    "manipulability {:.6e}, S-R damping {:.3e}",
                    sol.manipulability, sol.damping
                );
            }
        }
    }
    Ok(())
}

fn joints(text: &str) -> Result<[f64; ARM_DOF], CliError> {
    let deg = parse_list::<ARM_DOF>("--joints-deg", text)?;
    if let Some(bad) = deg.iter().find(|v| !v.is_finite()) {
        return Err(CliError::Usage {
            flag: "--joints-deg".into(),
            problem: format!("joint angles must be finite, got {bad}"),
        });
    }
    Ok(deg.map(f64::to_radians))
}

fn user_weights(text: &str) -> Result<UserWeights, CliError> {
    let w = parse_list::<9>("--weights", text)?;
    if let Some(bad) = w.iter().find(|v| v.is_nan() || **v <= 0.0) {
        return Err(CliError::Usage {
            flag: "--weights".into(),
            problem: format!("weights must be positive (or inf to lock), got {bad}"),
        });
    }
    Ok(UserWeights::from_array(w))
}
