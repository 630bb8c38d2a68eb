-- DONE: end a claim whose job is over (RedisQueue.done).
-- The job's work goes with its claim; a stale token (taken over since) changes nothing.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] token, [3] job.
-- Returns: 1 (also when the token no longer holds the job).

if release(ARGV[2], ARGV[3]) then redis.call('HDEL', work, ARGV[3]) end
return 1
