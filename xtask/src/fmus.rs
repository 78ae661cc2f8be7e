//! Every FMU of the workspace: the crate that exports it, its model identifier, its model
//! description and the words of its documentation page. `cargo xtask package` packages each.

use modeldesc::ModelDescription;

/// One FMU to package.
#[derive(Debug, Clone, Copy)]
pub struct FmuSpec {
    /// The cargo package of the thin `cdylib` crate that exports the model.
    pub package: &'static str,
    /// `modelIdentifier`: the cdylib's library name and the archive's base name.
    pub identifier: &'static str,
    /// The model's description (written as `modelDescription.xml`).
    pub description: fn() -> &'static ModelDescription,
    /// What the FMU does, for `documentation/index.html`.
    pub about: &'static str,
    /// How to use it, for `documentation/index.html`.
    pub usage: &'static str,
}

/// The workspace's FMUs.
pub const FMUS: &[FmuSpec] = &[
    FmuSpec {
        package: "fmu-dob-teleop",
        identifier: "dob_teleop",
        description: controller_fmu::description,
        about: "At each communication point the host sets the measured joint and Cartesian motion \
            and forces of both arms; the FMU returns the Cartesian force commands, the joint \
            torques and the disturbance estimates, and integrates the observer states exactly \
            over the step with the inputs held.",
        usage: "Run alone, the FMU keeps its inputs at their start values (both arms at rest in \
            the paper's initial poses), so the outputs show the controller's response to frozen \
            measurements; for closed-loop runs connect a plant to the inputs (e.g. the \
            project's teleop command with its rapier2d plant).",
    },
    FmuSpec {
        package: "fmu-dob-teleop-3link",
        identifier: "dob_teleop_3link",
        description: controller_fmu::three_link_description,
        about: "The same controller for two planar three-link arms in the task space (x, y, \
            phi), phi the tip link's angle: at each communication point the host sets the \
            measured joint and task-space motion and forces (phi's force is a torque) of both \
            arms; the FMU returns the task-space commands, the joint torques and the \
            disturbance estimates, and integrates the observer states exactly over the step \
            with the inputs held.",
        usage: "Run alone, the FMU keeps its inputs at their start values (both arms at rest in \
            the documented three-link poses, the paper's two-link poses with a wrist link), so \
            the outputs show the controller's response to frozen measurements; for closed-loop \
            runs connect a three-link plant to the inputs. The nominal arms are set per link: \
            master.nominal.link[i].mass, .length, .com, .inertia.",
    },
    FmuSpec {
        package: "fmu-master-site",
        identifier: "master_site",
        description: plant_fmu::master_description,
        about: "The master arm with the operator's hand (impedance and exogenous force fh*) on \
                the analytic equations of motion. At each communication point the host sets the \
                Cartesian force f and joint torques tau (applied as J^T f + tau through the true \
                Jacobian); the FMU integrates the arm exactly for the held inputs with its own \
                integrator and returns q, qd, x, xd, xdd and the hand force fh.",
        usage: "Connect controller.master.f[i] -> f[i] (cartesian_force actuation) or \
                controller.master.tau[i] -> tau[i] (joint_torque), and q, qd, x, xd, xdd, fh \
                back to the controller's master inputs. Parameters default to the paper \
                scenario (scenarios/paper.toml).",
    },
    FmuSpec {
        package: "fmu-slave-site",
        identifier: "slave_site",
        description: plant_fmu::slave_description,
        about: "The slave arm with its environment (spring-damper, compliant wall or free \
                space) on the analytic equations of motion. At each communication point the \
                host sets f and tau (applied as J^T f + tau); the FMU integrates the arm exactly \
                for the held inputs and returns q, qd, x, xd, xdd, the environment force fe and \
                the contact force and penetration.",
        usage: "Connect controller.slave.f[i] -> f[i] or controller.slave.tau[i] -> tau[i], and \
                q, qd, x, xd, xdd, fe back to the controller's slave inputs. Parameters default \
                to the paper scenario (scenarios/paper.toml).",
    },
    FmuSpec {
        package: "fmu-master-site-3link",
        identifier: "master_site_3link",
        description: plant_fmu::master_3link_description,
        about: "A planar three-link master arm with the operator's hand (translational \
                impedance, a rotational spring-damper on phi, exogenous force fh*) on the \
                analytic equations of motion, in the task space (x, y, phi), phi the tip link's \
                angle. At each communication point the host sets f[1..3] (f[3] a torque on phi) \
                and tau[1..3] (applied as J^T f + tau through the true Jacobian); the FMU \
                integrates the arm exactly for the held inputs and returns q, qd, x, xd, xdd and \
                the hand force fh, three components each.",
        usage: "Connect controller.master.f[i] -> f[i] or controller.master.tau[i] -> tau[i] of \
                dob_teleop_3link, and q, qd, x, xd, xdd, fh back to its master inputs. The true \
                arm is set per link: arm.link[i].mass, .length, .com, .inertia; the defaults are \
                dob_teleop_3link's true arms and poses.",
    },
    FmuSpec {
        package: "fmu-slave-site-3link",
        identifier: "slave_site_3link",
        description: plant_fmu::slave_3link_description,
        about: "A planar three-link slave arm with its environment (spring-damper with a \
                rotational part on phi, compliant wall or free space) on the analytic equations \
                of motion, in the task space (x, y, phi). At each communication point the host \
                sets f and tau (three components each); the FMU integrates the arm exactly for \
                the held inputs and returns q, qd, x, xd, xdd, the environment force fe and the \
                contact force and penetration.",
        usage: "Connect controller.slave.f[i] -> f[i] or controller.slave.tau[i] -> tau[i] of \
                dob_teleop_3link, and q, qd, x, xd, xdd, fe back to its slave inputs. The true \
                arm is set per link (arm.link[i].*); the defaults are dob_teleop_3link's true \
                arms and poses.",
    },
    FmuSpec {
        package: "fmu-master-site-rapier",
        identifier: "master_site_rapier",
        description: plant_fmu::master_rapier_description,
        about: "The master arm with the operator's hand (impedance and exogenous force fh*) as \
                a rapier2d-f64 multibody in a world of its own. At each communication point the \
                host sets f and tau (applied as J^T f + tau through the true Jacobian); the FMU \
                steps rapier with the inputs held and returns q, qd, x, xd, the acceleration xdd \
                realised by the last internal step and the hand force fh.",
        usage: "Connected like master_site (same variable names and value references); the \
                rapier options are the parameters rapier.*. Parameters default to the paper \
                scenario (scenarios/paper.toml).",
    },
    FmuSpec {
        package: "fmu-slave-site-rapier",
        identifier: "slave_site_rapier",
        description: plant_fmu::slave_rapier_description,
        about: "The slave arm with its environment (spring-damper, compliant wall, rigid wall \
                resolved by rapier's contact solver, or free space) as a rapier2d-f64 multibody \
                in a world of its own. At each communication point the host sets f and tau; the \
                FMU steps rapier with the inputs held and returns q, qd, x, xd, the realised xdd, \
                the environment force fe and the contact force and penetration.",
        usage: "Connected like slave_site (same variable names and value references); the \
                rapier options are the parameters rapier.*. Parameters default to the paper \
                scenario (scenarios/paper.toml).",
    },
    FmuSpec {
        package: "fmu-master-site-rapier-3link",
        identifier: "master_site_rapier_3link",
        description: plant_fmu::master_rapier_3link_description,
        about: "The planar three-link master arm with the operator's hand (impedance on x, y, \
                rotational spring-damper on phi) as a rapier2d-f64 multibody in a world of its \
                own, in the task space (x, y, phi). At each communication point the host sets f \
                and tau (three components each); the FMU steps rapier with the inputs held and \
                returns q, qd, x, xd, the realised xdd and the hand force fh.",
        usage: "Connected like master_site_3link (same variable names); the rapier options are \
                the parameters rapier.*. The defaults are master_site_3link's.",
    },
    FmuSpec {
        package: "fmu-slave-site-rapier-3link",
        identifier: "slave_site_rapier_3link",
        description: plant_fmu::slave_rapier_3link_description,
        about: "The planar three-link slave arm with its environment (spring-damper with a \
                rotational part on phi, compliant wall, rigid wall resolved by rapier's contact \
                solver, or free space) as a rapier2d-f64 multibody in a world of its own, in the \
                task space (x, y, phi). The FMU steps rapier with the inputs held and returns q, \
                qd, x, xd, the realised xdd, the environment force fe and the contact force and \
                penetration.",
        usage: "Connected like slave_site_3link (same variable names); the rapier options are \
                the parameters rapier.*. The defaults are slave_site_3link's.",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_description_names_its_fmu() {
        for f in FMUS {
            assert_eq!((f.description)().model_identifier(), f.identifier);
        }
        let mut ids: Vec<&str> = FMUS.iter().map(|f| f.identifier).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), FMUS.len(), "identifiers are unique");
    }
}
