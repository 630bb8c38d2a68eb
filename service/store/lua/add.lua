-- ADD: keep a new job (RedisJobStore.add); after keep_job_fn.lua.
-- KEYS: [1] the job's hash, [2] its client's listing or ''.
-- ARGV: [1] the job's id, [2] the safety TTL, [3] the creation time, [4..] the fields.
-- Returns: 1.

keep_job(KEYS[1], KEYS[2], ARGV[1], 2) return 1
