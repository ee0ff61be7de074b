//! Collision filtering (rapier interaction groups): the ball meets everything; a humanoid's links
//! meet only the ball, the table sensor and (floating mode) the floor; humanoids never touch each
//! other or themselves.

use rapier3d::prelude::*;

pub(crate) const G_BALL: Group = Group::GROUP_1;
pub(crate) const G_TABLE: Group = Group::GROUP_2;
pub(crate) const G_NET: Group = Group::GROUP_3;
pub(crate) const G_FLOOR: Group = Group::GROUP_4;
pub(crate) const G_PADDLE: Group = Group::GROUP_5;
pub(crate) const G_BODY_A: Group = Group::GROUP_6;
pub(crate) const G_BODY_B: Group = Group::GROUP_7;
pub(crate) const G_SENSOR: Group = Group::GROUP_8;

pub(crate) fn groups(memberships: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(memberships, filter, InteractionTestMode::And)
}
