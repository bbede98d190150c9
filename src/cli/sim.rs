//! `wmra sim`: drive the simulator open-loop and print the final observation.

use std::path::PathBuf;

use serde_json::{json, Map, Value};

use super::list::parse_list;
use super::CliError;
use crate::backend::sim::scene::Scenario;
use crate::backend::sim::{SimBackend, CONTROL_PERIOD_S};
use crate::backend::{Backend, Command, Limiter, LimiterConfig};
use crate::model::{RobotModel, ARM_DOF};

/// Arguments of `wmra sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Scenario file.
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Simulated seconds to run (rounded to whole 0.05 s control periods).
    #[arg(long)]
    pub seconds: f64,
    /// Chair command V,OMEGA (m/s, rad/s), through the Limiter.
    #[arg(long, allow_hyphen_values = true, default_value = "0,0")]
    pub chair: String,
    /// Arm joint rates r1,..,r7 (rad/s), through the Limiter.
    #[arg(long, allow_hyphen_values = true)]
    pub arm_rates: Option<String>,
    /// Print JSON: {"t":..,"chair_pose":[x,y,theta],"joints":[..],"wheels":[left,right],
    /// "ir_volts":{..}} (wheels: encoder angles, rad).
    #[arg(long)]
    pub json: bool,
}

/// Runs the simulator for the requested time and prints the result.
pub fn run(model: RobotModel, args: &SimArgs) -> Result<(), CliError> {
    if !(args.seconds.is_finite() && args.seconds >= 0.0) {
        return Err(CliError::Usage {
            flag: "--seconds".into(),
            problem: format!(
                "must be a non-negative number of seconds, got {}",
                args.seconds
            ),
        });
    }
    let [v, omega] = parse_list::<2>("--chair", &args.chair)?;
    let rates = match &args.arm_rates {
        Some(text) => parse_list::<ARM_DOF>("--arm-rates", text)?,
        None => [0.0; ARM_DOF],
    };
    let scenario = Scenario::load(&args.scene)?;
    let command = Command {
        arm_rates_rad_s: rates,
        chair_v_m_s: v,
        chair_omega_rad_s: omega,
        ..Command::stop()
    };
    let ir_names: Vec<String> = model.sensors.ir.iter().map(|s| s.link.clone()).collect();
    let mut backend = Limiter::new(SimBackend::new(model, &scenario)?, LimiterConfig::default());
    let ticks = (args.seconds / CONTROL_PERIOD_S).round() as u64;
    let mut obs = backend.read()?;
    for _ in 0..ticks {
        backend.write(&command)?;
        obs = backend.read()?;
    }
    let pose = backend.inner().world().chair_pose();
    let ir: Map<String, Value> = ir_names
        .iter()
        .zip(&obs.ir_volts)
        .map(|(n, v)| (n.clone(), json!(v)))
        .collect();
    if args.json {
        println!(
            "{}",
            json!({"t": obs.t_s, "chair_pose": pose, "joints": obs.arm_q_rad, "wheels": obs.wheel_angles_rad, "ir_volts": ir})
        );
    } else {
        println!("t {:.3} s", obs.t_s);
        println!(
            "chair pose (world): x {:.4} m, y {:.4} m, theta {:.4} rad",
            pose[0], pose[1], pose[2]
        );
        let deg: Vec<String> = obs
            .arm_q_rad
            .iter()
            .map(|q| format!("{:.2}", q.to_degrees()))
            .collect();
        println!("arm joints (deg): [{}]", deg.join(", "));
        println!("gripper opening {:.4} m", obs.gripper_opening_m);
        for (n, v) in ir_names.iter().zip(&obs.ir_volts) {
            println!("{n:<16} {v:.3} V");
        }
    }
    Ok(())
}
