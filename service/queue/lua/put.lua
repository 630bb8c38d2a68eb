-- PUT: admit a job to its client's line (RedisQueue.put, RedisQueue.admit).
-- KEYS[1..9]: lines.lua's. KEYS[10], KEYS[11] (admit only): the job's hash and its
--   client's listing or '' (keep_job_fn.lua).
-- ARGV: [1] line prefix, [2] limit, [3] client limit, [4] job, [5] client, [6] wall time,
--   [7] reserve ('' for the default), [8] work; admit only: [9] the job's safety TTL,
--   [10] its creation time, [11..] its fields (keep_job_fn.lua's, from 9).
-- Returns: 'queued', 'full' or 'client_full'.

-- service.queue.admission, in the script so that counts and queueing are one step.
-- redis-py resends a script whose reply timed out: a job already kept (or still waiting)
-- was queued by the first run, and must not count against its own client's share.
if (KEYS[10] and redis.call('EXISTS', KEYS[10]) == 1)
    or redis.call('ZSCORE', waiting, ARGV[4]) then
  return 'queued'
end
local total, limit, share = redis.call('ZCARD', waiting), tonumber(ARGV[2]), tonumber(ARGV[3])
local reserve = tonumber(ARGV[7]) or math.min(share, limit)
if total >= limit + reserve then return 'full' end
local client = ARGV[5]
local own = redis.call('ZCARD', line_of(client))
if own >= share then
  if total > own then return 'client_full' end
  if total >= limit then return 'full' end
end
if KEYS[10] then keep_job(KEYS[10], KEYS[11], ARGV[4], 9) end
local place = redis.call('INCR', seq)
redis.call('ZADD', waiting, ARGV[6], ARGV[4])
redis.call('ZADD', line_of(client), place, ARGV[4])
redis.call('HSET', work, ARGV[4], ARGV[8])
if not redis.call('ZSCORE', lines, client) then redis.call('ZADD', lines, place, client) end
ring(true)
return 'queued'
