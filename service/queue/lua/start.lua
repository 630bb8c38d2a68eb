-- START: claim a job as TAKE does and mark it running in its record, in one step
--   (RedisQueue.start); after lines.lua, take_fn.lua.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] node, [3] lease seconds, [4] the room channel, [5] the job
--   records' prefix (<p>:job:), [6] the wall time it starts (JSON).
-- Returns: TAKE's four, then the record as HGETALL gives it after the marking: status
--   "running", started [6], one more attempt; a finished job's unchanged, a gone job's empty.
--   False (nil) if nothing waits.

local found = take(ARGV[2], ARGV[3], ARGV[4])
if not found then return false end
local record = ARGV[5] .. found[1]
local status = redis.call('HGET', record, 'status')
if status and status ~= '"succeeded"' and status ~= '"failed"' and status ~= '"cancelled"'
then
  redis.call('HSET', record, 'status', '"running"', 'started', ARGV[6])
  redis.call('HINCRBY', record, 'attempts', 1)
end
found[5] = redis.call('HGETALL', record)
return found
