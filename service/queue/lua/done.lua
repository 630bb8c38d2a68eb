-- DONE: end a claim whose job is over (RedisQueue.done), and record how long it ran.
-- The job's work goes with its claim; a stale token (taken over since) changes nothing.
-- KEYS[1..9]: lines.lua's; [10] the runs ("seconds work" of the last 50).
-- ARGV: [1] line prefix, [2] token, [3] job, [4] the seconds its worker took, or ''.
-- Returns: 1 (also when the token no longer holds the job).

local job_work = redis.call('HGET', work, ARGV[3]) or '1'
if release(ARGV[2], ARGV[3]) then redis.call('HDEL', work, ARGV[3]) end
if ARGV[4] ~= '' then
  redis.call('LPUSH', KEYS[10], ARGV[4] .. ' ' .. job_work)
  redis.call('LTRIM', KEYS[10], 0, 49)
end
return 1
