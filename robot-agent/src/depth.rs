//! An agent's side of a depth camera (a profile with `depth_camera =
//! true`): it reads each step's image, in place in shared memory, before
//! it answers the step's slice, and checks that every pixel arrived
//! ([`DepthImage::intact`]). The controller does not see the image, so a
//! camera changes no run; what the agent read it says on stderr when the
//! run ends (`robot-agent I: N depth images read, intact; M missing`).

use anyhow::{Result, bail};
use fleet_core::channels::{self, ChannelError, Ipc, Subscriber};
use fleet_core::config::Setup;
use fleet_core::wire::DepthImage;
use iceoryx2::prelude::Node;

/// One robot's depth subscription and what came through it.
pub struct DepthIn {
    images: Subscriber<DepthImage>,
    robot: usize,
    read: u64,
    missing: u64,
}

impl DepthIn {
    /// Subscribe to robot `robot`'s images, if its profile has a camera.
    pub fn open(node: &Node<Ipc>, fleet: &str, setup: &Setup, robot: usize) -> Result<Option<DepthIn>, ChannelError> {
        if !setup.profiles[robot].depth_camera {
            return Ok(None);
        }
        let images = channels::subscriber(&channels::depth(node, fleet, robot)?)?;
        Ok(Some(DepthIn { images, robot, read: 0, missing: 0 }))
    }

    /// Read the image of `step` (the arena publishes it before the slice):
    /// older ones are passed over; a damaged one is an error.
    pub fn read(&mut self, step: u32) -> Result<()> {
        while let Some(sample) = self.images.receive().map_err(channels::failed("receive a depth image"))? {
            let image = sample.payload();
            if image.step < step {
                continue;
            }
            if image.step > step || image.robot as usize != self.robot {
                bail!(
                    "robot {}'s depth image of step {step} came as robot {}'s of step {}",
                    self.robot,
                    image.robot,
                    image.step
                );
            }
            if !image.intact() {
                bail!(
                    "robot {}'s depth image of step {step} arrived damaged (its checksum does not match)",
                    self.robot
                );
            }
            self.read += 1;
            return Ok(());
        }
        self.missing += 1;
        Ok(())
    }

    /// Say on stderr what was read.
    pub fn report(&self) {
        let line = format!(
            "robot-agent {}: {} read, intact; {} missing\n",
            self.robot,
            fleet_core::text::count(self.read, "depth image"),
            self.missing
        );
        let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
    }
}
