-- HAND_BACK: put a claimed job back at the front of its client's line (RedisQueue.hand_back).
-- As the embedded queue does; a job already waiting stays as it is.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] token ('' for none), [3] job, [4] client, [5] wall time.
-- Returns: 1 if the job waits again, 0 if the token holds no claim of it or it waits.

local job, client = ARGV[3], ARGV[4]
if ARGV[2] ~= '' and not release(ARGV[2], job) then return 0 end  -- not this node's now
if redis.call('ZSCORE', waiting, job) then return 0 end
local first = redis.call('ZRANGE', line_of(client), 0, 0, 'WITHSCORES')[2]
redis.call('ZADD', waiting, ARGV[5], job)
redis.call('ZADD', line_of(client), first and tonumber(first) - 1 or 0, job)
relist(client)
ring(true)
return 1
