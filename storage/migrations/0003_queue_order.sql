-- The queue is leased oldest first, ties by id: index exactly that order, so a lease reads the
-- first pending rows instead of sorting every pending match created in the same millisecond.
DROP INDEX matches_status;
CREATE INDEX matches_status ON matches (status, created_ms, match_id);
