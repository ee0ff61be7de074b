//! The vocabulary the world and the referee share: which side a player is on and what the ball
//! touched (decoded from a collider's user data).

/// A player's side of the table: A plays at x < 0 facing +x, B at x > 0 facing -x.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Side {
    /// x < 0.
    A,
    /// x > 0.
    B,
}

impl Side {
    /// Both sides, in player-index order.
    pub const BOTH: [Side; 2] = [Side::A, Side::B];
    /// 0 for A, 1 for B.
    pub fn index(self) -> usize {
        match self {
            Side::A => 0,
            Side::B => 1,
        }
    }
    /// The other side.
    pub fn other(self) -> Side {
        match self {
            Side::A => Side::B,
            Side::B => Side::A,
        }
    }
    /// From a player index.
    pub fn from_index(i: usize) -> Side {
        if i == 0 { Side::A } else { Side::B }
    }
    /// +1 for A (faces +x), -1 for B: multiplies world x and y to get own-frame x and y.
    pub fn sign(self) -> f32 {
        match self {
            Side::A => 1.0,
            Side::B => -1.0,
        }
    }
    /// The side of the table a world x coordinate lies on.
    pub fn of_x(x: f64) -> Side {
        if x < 0.0 { Side::A } else { Side::B }
    }
}

/// What the ball touched, decoded from a collider's user data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The playing surface (which half is decided from the contact point).
    Table,
    /// The net.
    Net,
    /// The floor.
    Floor,
    /// A player's paddle blade.
    Paddle(Side),
    /// Any other link of a player's humanoid.
    Body(Side),
    /// The table's sensor volume (only humanoids meet it).
    TableSensor,
    /// The ball itself.
    Ball,
}

impl Surface {
    pub(crate) fn code(self) -> u128 {
        match self {
            Surface::Table => 1,
            Surface::Net => 2,
            Surface::Floor => 3,
            Surface::Paddle(Side::A) => 4,
            Surface::Paddle(Side::B) => 5,
            Surface::Body(Side::A) => 6,
            Surface::Body(Side::B) => 7,
            Surface::TableSensor => 8,
            Surface::Ball => 9,
        }
    }
    /// Decodes a collider's user data.
    pub fn from_code(code: u128) -> Option<Surface> {
        Some(match code {
            1 => Surface::Table,
            2 => Surface::Net,
            3 => Surface::Floor,
            4 => Surface::Paddle(Side::A),
            5 => Surface::Paddle(Side::B),
            6 => Surface::Body(Side::A),
            7 => Surface::Body(Side::B),
            8 => Surface::TableSensor,
            9 => Surface::Ball,
            _ => return None,
        })
    }
}
