-- A match whose lease expired keeps its lease_id (and lease_worker) while it waits in the queue,
-- so the expired lease's result is still accepted until the match is leased again; finding the
-- matches a worker row holds (before it is pruned) is an index lookup.
CREATE INDEX matches_lease_worker ON matches (lease_worker);
