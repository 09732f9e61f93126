//! Who may join a run: one plant (the one we spawned), one controller (spawned, or the first
//! external one), all built against our schema. Everyone else gets a refusal that says why.

use std::collections::HashMap;

use imp_loop_wire::{Hello, LayoutFingerprint, Role};
use imp_schemas::{Verdict, HELLO_MAGIC};

/// An admitted participant, as it introduced itself.
#[derive(Debug, Clone)]
pub struct Admitted {
    pub name: String,
    pub pid: u32,
}

/// Which process may take each role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expect {
    /// Only the process we spawned (its pid).
    Pid(u32),
    /// The first one that asks (external controller).
    Anyone,
}

pub struct Admission {
    run_id: String,
    plant: Expect,
    controller: Expect,
    admitted_plant: Option<Admitted>,
    admitted_controller: Option<Admitted>,
    /// Answers already given, so a re-sent hello gets the same verdict.
    answered: HashMap<u64, Verdict>,
}

impl Admission {
    pub fn new(run_id: &str, plant: Expect, controller: Expect) -> Self {
        Admission {
            run_id: run_id.to_string(),
            plant,
            controller,
            admitted_plant: None,
            admitted_controller: None,
            answered: HashMap::new(),
        }
    }

    pub fn admitted(&self, role: Role) -> Option<&Admitted> {
        match role {
            Role::Plant => self.admitted_plant.as_ref(),
            Role::Controller => self.admitted_controller.as_ref(),
        }
    }

    pub fn complete(&self) -> bool {
        self.admitted_plant.is_some() && self.admitted_controller.is_some()
    }

    /// The verdict for one hello; `None` for samples that are not hellos at all.
    pub fn answer(&mut self, hello: &Hello) -> Option<Verdict> {
        if hello.magic != HELLO_MAGIC {
            return None;
        }
        if let Some(verdict) = self.answered.get(&hello.nonce) {
            return Some(*verdict);
        }
        let verdict = self.decide(hello);
        self.answered.insert(hello.nonce, verdict);
        Some(verdict)
    }

    fn decide(&mut self, hello: &Hello) -> Verdict {
        let who = format!("{:?} (pid {})", hello.name(), hello.pid);
        let refuse = |why: String| {
            eprintln!("orchestrator: refused {who}: {why}");
            Verdict::new(hello.nonce, false, &why)
        };
        let ours = LayoutFingerprint::current();
        if hello.layout() != ours {
            return refuse(format!(
                "built against {}, run speaks {ours}",
                hello.layout()
            ));
        }
        let Some(role) = Role::from_wire(hello.role) else {
            return refuse(format!("unknown role {}", hello.role));
        };
        let (expect, slot) = match role {
            Role::Plant => (self.plant, &mut self.admitted_plant),
            Role::Controller => (self.controller, &mut self.admitted_controller),
        };
        if let Some(current) = slot {
            return refuse(format!(
                "a {} is already attached to run {} ({:?}, pid {})",
                role.as_str(),
                self.run_id,
                current.name,
                current.pid
            ));
        }
        if let Expect::Pid(pid) = expect {
            if pid != hello.pid {
                return refuse(format!(
                    "run {} takes the {} it spawned (pid {pid})",
                    self.run_id,
                    role.as_str()
                ));
            }
        }
        *slot = Some(Admitted {
            name: hello.name(),
            pid: hello.pid,
        });
        Verdict::new(
            hello.nonce,
            true,
            &format!("welcome to run {}", self.run_id),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(role: Role, pid: u32, nonce: u64) -> Hello {
        Hello::new(role, pid, nonce, "test")
    }

    #[test]
    fn admits_the_spawned_plant_and_the_first_external_controller_only() {
        let mut admission = Admission::new("r", Expect::Pid(10), Expect::Anyone);
        assert!(!admission
            .answer(&hello(Role::Plant, 11, 1))
            .unwrap()
            .is_accepted());
        assert!(admission
            .answer(&hello(Role::Plant, 10, 2))
            .unwrap()
            .is_accepted());
        assert!(admission
            .answer(&hello(Role::Controller, 20, 3))
            .unwrap()
            .is_accepted());
        let second = admission.answer(&hello(Role::Controller, 21, 4)).unwrap();
        assert!(!second.is_accepted());
        assert!(
            second.message().contains("already attached"),
            "{}",
            second.message()
        );
        // A re-sent hello gets the same (positive) answer, not "already attached".
        assert!(admission
            .answer(&hello(Role::Controller, 20, 3))
            .unwrap()
            .is_accepted());
        assert!(admission.complete());
        assert_eq!(admission.admitted(Role::Controller).unwrap().pid, 20);
    }

    #[test]
    fn refuses_another_schema_naming_both_versions() {
        let mut admission = Admission::new("r", Expect::Anyone, Expect::Anyone);
        let mut stale = hello(Role::Controller, 1, 1);
        stale.schema_version = 999;
        let verdict = admission.answer(&stale).unwrap();
        assert!(!verdict.is_accepted());
        let message = verdict.message();
        assert!(
            message.contains("v999")
                && message.contains(&format!("v{}", imp_schemas::SCHEMA_VERSION)),
            "{message}"
        );
    }
}
