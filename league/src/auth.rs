//! Bearer-token roles: which token a call carries and whether its role may make the call.

use tonic::{Request, Status};

/// Bearer tokens per role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tokens {
    /// Workers.
    pub worker: String,
    /// Learners.
    pub learner: String,
    /// Administrators (league writes).
    pub admin: String,
    /// Dashboard readers (read-only); empty: none.
    pub dashboard: String,
}

/// Roles a token can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A worker.
    Worker,
    /// A learner.
    Learner,
    /// An administrator.
    Admin,
    /// A dashboard reader: reads only, and only where reads need a token.
    Reader,
}

impl Tokens {
    /// Checks the request's `authorization: Bearer <token>` for `role`: none or unknown is
    /// UNAUTHENTICATED, another role's token is PERMISSION_DENIED.
    pub fn check<T>(&self, req: &Request<T>, role: Role) -> Result<(), Status> {
        self.check_headers(req.metadata().as_ref(), role)
    }

    /// [`Tokens::check`] on a call's HTTP headers (what [`crate::gate`] reads before the body).
    pub fn check_headers(&self, headers: &http::HeaderMap, role: Role) -> Result<(), Status> {
        let Some(value) = headers.get("authorization") else {
            return Err(Status::unauthenticated("missing bearer token"));
        };
        let token = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .ok_or_else(|| Status::unauthenticated("malformed authorization header"))?;
        // Every token is compared, each in time independent of where the bytes differ.
        let (admin, worker, learner, reader) = (
            ct_eq(token, &self.admin),
            ct_eq(token, &self.worker),
            ct_eq(token, &self.learner),
            !self.dashboard.is_empty() && ct_eq(token, &self.dashboard),
        );
        let held = if admin {
            Role::Admin
        } else if worker {
            Role::Worker
        } else if learner {
            Role::Learner
        } else if reader {
            Role::Reader
        } else {
            return Err(Status::unauthenticated("unknown token"));
        };
        if held == role {
            Ok(())
        } else {
            Err(Status::permission_denied(format!(
                "a {held:?} token cannot do this"
            )))
        }
    }
}

/// Whether `a` equals `b`, in time that depends on their lengths only, not on where they
/// differ (a token check that stops at the first wrong byte tells an attacker how many are
/// right).
pub fn ct_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut diff = u8::from(a.len() != b.len());
    for (x, y) in a.iter().zip(b) {
        diff |= x ^ y;
    }
    std::hint::black_box(diff) == 0
}

#[cfg(test)]
mod tests {
    use super::ct_eq;

    #[test]
    fn constant_time_equality_is_equality() {
        assert!(ct_eq("0123456789abcdef", "0123456789abcdef"));
        assert!(!ct_eq("0123456789abcdef", "0123456789abcdeF"));
        assert!(!ct_eq("0123456789abcdef", "0123456789abcde"));
        assert!(!ct_eq("", "x"));
        assert!(ct_eq("", ""));
    }
}
