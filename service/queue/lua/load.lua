-- LOAD: what Retry-After is reckoned from (RedisQueue.load); after lines.lua, live_fn.lua.
-- The jobs' work is read a thousand at a time: unpack has a limit of a few thousand, and
--   at most PLANNER_JOBS__MAX_QUEUE and its reserve wait.
-- KEYS[1..9]: lines.lua's; [10] the runs (list of "seconds work"), [11] the set of nodes.
-- ARGV: [1] line prefix, [2] the prefix of node keys.
-- Returns: {jobs waiting, their work (a string; 1 for a job without any), the runs,
--   the live nodes' beats}.

local jobs = redis.call('ZRANGE', waiting, 0, -1)
local total = 0
for first = 1, #jobs, 1000 do
  local last = math.min(first + 999, #jobs)
  for _, w in ipairs(redis.call('HMGET', work, unpack(jobs, first, last))) do
    total = total + (tonumber(w) or 1)
  end
end
return {#jobs, tostring(total), redis.call('LRANGE', KEYS[10], 0, -1), live(KEYS[11], ARGV[2])}
